# A service stop from 20 m/s with a demand the rail carries (dry rails):
# protection must stay inactive and the wheel gets exactly the demand.
name: good_adhesion_stop
creep: dry
initial: {v: 20.0}
demand:
  - {t: 0.0, torque: 1000.0}
  - {t: 3.0, torque: -1500.0, ramp: 0.5}
end: {standstill_hold: 1.0, max_duration: 90.0}
