# Braking from 108 km/h over a low-adhesion stretch whose adhesion recovers
# gradually (track low_adhesion_recovery).
name: track_low_adhesion_recovery
track: low_adhesion_recovery
wheel_positions: [0.0, 2.5, 15.0, 17.5]   # m behind the front: two bogies, 2.5 m wheelbase
initial: {v: 30.0}
demand:
  - {t: 0.0, torque: -4000.0, ramp: 0.5}
end: {standstill_hold: 2.0, max_duration: 90.0}
