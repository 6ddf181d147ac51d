# The paper's section 5, Fig. 7: as Fig. 6 on critical rails (steeper falling branch).
name: fig7
creep: {mu0: 0.15, A: 0.15, B: 0.95, KA: 250.0, KS: 100.0}
initial: {v: 0.0}
demand:
  - {t: 0.0, torque: 4000.0}
  - {t: 10.0, torque: -4000.0}
end: {standstill_hold: 2.0, max_duration: 60.0}
