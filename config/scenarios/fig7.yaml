# The paper's section 5, Fig. 7: as Fig. 6 on critical rails (steeper falling
# branch). 4000 N m driving, then 4000 N m braking. On these rails the drive's
# 4000 N m exceeds the adhesion only from about 10 m/s (the creep-force peak
# falls with speed: 4330 N m at 2 m/s, 3580 N m at 10 m/s), which the vehicle
# reaches at t = 10.4 s: the driving phase lasts 15 s, so that the creep
# velocity loop (wheelskid protection) acts before the brake is applied.
name: fig7
creep: {mu0: 0.15, A: 0.15, B: 0.95, KA: 250.0, KS: 100.0}
initial: {v: 0.0}
demand:            # T_des = T_D,des - T_B,des [N m], from time t [s]
  - {t: 0.0, torque: 4000.0}
  - {t: 15.0, torque: -4000.0}
end: {standstill_hold: 2.0, max_duration: 60.0}
