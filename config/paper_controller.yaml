# The paper's own controller, on top of config/sdbm.yaml: both loops are the
# lead compensator (54), G_C(s) = K_R (T_V s + 1) / (T s + 1), with a fixed
# gain: no integral action (T_I = 0), no speed schedule. Only the controller's
# gains differ from the shipped one.
#   sdbm launch --scenario fig7 --params config/paper_controller.yaml
#   sdbm analyze design --config config/design_paper.yaml
# A fixed creepage gain must hold the unstable pole over the whole speed
# range (the loop gain falls as 1/v, eq. 39): K_R, T_V and T below are the
# design check's suggestion for schedule none at 200 Hz with the graph's one
# sample of delay (`sdbm analyze design --suggest`), then rounded; the
# creep-velocity loop keeps the shipped lead without its integrator.
# The paper's fixed references too: s_R = 0.3 and v_s,R = -3 m/s (no adhesion seeking).
/**/controller:
  ros__parameters:
    s_seek: {enabled: false}
    v_s_seek: {enabled: false}
    wsp: {K_R: 27600.0, T_V: 0.0475, T: 0.006, T_I: 0.0, T_F: 0.0, schedule: none}
    wkp: {K_R: 9100.0, T_V: 0.021, T: 0.005, T_I: 0.0, schedule: none}
