# The paper's section 5, Fig. 6: 4000 N m driving, then 4000 N m braking on
# slippery rails with the nominal creep-force parameters.
name: fig6
creep: {mu0: 0.1, A: 0.4, B: 0.6, KA: 250.0, KS: 100.0}
initial: {v: 0.0}
demand:            # T_des = T_D,des - T_B,des [N m], from time t [s]
  - {t: 0.0, torque: 4000.0}
  - {t: 10.0, torque: -4000.0}
end: {standstill_hold: 2.0, max_duration: 60.0}
