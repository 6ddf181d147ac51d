# A counter-example for `sdbm analyze design`: the shipped WSP loop without
# its speed schedules (the low-speed ones too), with K_R set so that the loop
# gain at v_min equals the scheduled one (62000 * 0.8333 / 10, without
# v_sched_low). It is stable at v_min, but the
# creepage loop's gain falls as 1/v (G_WR2 = G_WR1 / v, eq. 39) while the
# worst-case pole falls more slowly: the check fails at a few m/s.
params: sdbm.yaml
box: box_slippery.yaml
loop_delay_samples: graph
speed_points: 40
requirements: {phase_margin_deg: 30.0, gain_margin_db: 3.0}
controller:
  wsp: {K_R: 5170.0, schedule: none, v_sched_low: 0.0, v_filter_low: 0.0}
