# A stop from 100 km/h on low adhesion (leaves on the rail): the brake demand
# is ramped in over 0.5 s, far above what the rail can carry.
name: low_adhesion_stop
creep: {mu0: 0.08, A: 0.3, B: 0.8, KA: 250.0, KS: 100.0}
initial: {v: 27.8}
demand:
  - {t: 0.0, torque: 0.0}
  - {t: 1.0, torque: -4000.0, ramp: 0.5}
end: {standstill_hold: 2.0, max_duration: 120.0}
