# A long low-adhesion stop from 160 km/h (track long_low_adhesion: leaves, and
# oil on 150 m of it).
name: track_long_low_adhesion
track: long_low_adhesion
wheel_positions: [0.0, 0.0, 12.0, 12.0]
initial: {v: 44.4}
demand:
  - {t: 0.0, torque: -4000.0, ramp: 0.5}
end: {standstill_hold: 2.0, max_duration: 300.0}
