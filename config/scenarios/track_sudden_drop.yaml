# Braking from 90 km/h on dry rail into a sudden drop to low adhesion (leaves)
# at 120 m (track sudden_drop): the protection takes over where the wheel meets
# the patch. A vehicle of four SDBMs: two wheels on the leading axle, two on the
# trailing one 12 m behind.
name: track_sudden_drop
track: sudden_drop
wheel_positions: [0.0, 0.0, 12.0, 12.0]
initial: {v: 25.0}
demand:
  - {t: 0.0, torque: -4000.0, ramp: 0.5}
end: {standstill_hold: 2.0, max_duration: 80.0}
