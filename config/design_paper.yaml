# Design check of the paper's own controller (config/paper_controller.yaml):
# `sdbm analyze design --config config/design_paper.yaml`
params: [sdbm.yaml, paper_controller.yaml]   # applied in order, as several --params-file
box: box_slippery.yaml
loop_delay_samples: graph
speed_points: 40
requirements: {phase_margin_deg: 30.0, gain_margin_db: 3.0}
nonlinear_check:
  sets: [fig6, fig7]
  brake_demand: 4000.0
  drive_demand: 6000.0
