# Design check of the shipped controller: `sdbm analyze design --config config/design.yaml`
params: sdbm.yaml            # the nodes' parameter file (vehicle, actuators, controller, rates)
box: box_slippery.yaml       # uncertain rail conditions and speed range
loop_delay_samples: graph    # the node graph's delay (sdbm_ros.core.schedule): one sample
speed_points: 40             # log-spaced speeds checked over the box's v range
requirements: {phase_margin_deg: 30.0, gain_margin_db: 3.0}
nonlinear_check:             # steady-state tracking with the nonlinear core model in closed loop
  sets: [fig6, fig7]
  brake_demand: 4000.0       # N m, from v = 20 m/s
  drive_demand: 6000.0       # N m, from v = 1 m/s
