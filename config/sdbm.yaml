# Parameters of every node of one SDBM. `/**/node:` applies in every
# namespace (/sdbm1, /sdbm2, ...). Floats are written as floats.
# Units and ranges: `sdbm param describe` and docs/parameters.md (generated from the table).
/**/plant:
  ros__parameters:
    rate_hz: 200.0            # Hz; integrates with adaptive substeps inside
    vehicle: {M: 30000.0, n: 4, R: 0.46, lam: 1.1, k: 1.0, v_reg: 0.01}
    creep: {mu0: 0.1, A: 0.4, B: 0.6, KA: 250.0, KS: 100.0}   # Fig. 6; a scenario overrides it
    initial_v: 0.0
/**/brake:
  ros__parameters:
    rate_hz: 200.0
    tau: 0.07                 # s, hydraulic brake (eq. 20): 50-100 ms is typical
    T_max: 8000.0             # N m
    rate_limit: 0.0           # N m/s, 0 = none
    ref_timeout: 0.05         # s: without a reference, go to the fail-safe torque
    failsafe: demand          # the driver's braking demand (the WSP valves lose power)
/**/drive:
  ros__parameters:
    rate_hz: 200.0
    tau: 0.008                # s, SR drive torque loop (eq. 19): 5-10 ms is typical
    T_max: 6000.0
    rate_limit: 0.0
    ref_timeout: 0.05
    failsafe: fixed           # failsafe_torque: 0 N m
/**/controller:
  ros__parameters:
    rate_hz: 200.0
    s_ref: 0.3                # creepage reference when braking (paper, section 5)
    v_s_ref: -3.0             # m/s, creep velocity reference when driving
    v_cutoff: 0.8333          # m/s = 3 km/h (UIC 541-05)
    v_cutoff_hyst: 0.1389     # m/s = 0.5 km/h
    stale_timeout: 0.05       # s: measurements older than this: fault, full brake demand (10 samples)
    demand_timeout: 0.1       # s: no valid demand: brake with the last braking demand, at least failsafe_brake
    failsafe_brake: 4000.0    # N m
    max_vent_time: 7.0        # s: longest continuous brake release while braking is demanded (Open Rails: 7 s)
    vent_fraction: 0.2        # the brake counts as vented below this share of the demand
    # checked over config/box_slippery.yaml at 200 Hz with the graph's one sample of
    # loop delay by `sdbm analyze design --config config/design.yaml`
    wsp: {K_R: 62000.0, T_V: 0.13, T: 0.0065, T_I: 0.5, T_F: 0.0075, schedule: speed, v_ref: 10.0, v_sched_min: 0.5, v_sched_max: 20.0, v_sched_low: 1.0, v_filter_low: 1.1}
    wkp: {K_R: 9100.0, T_V: 0.021, T: 0.005, T_I: 0.5, schedule: none, v_ref: 10.0, v_sched_min: 0.5}
/**/driver:
  ros__parameters:
    rate_hz: 200.0
    scenario: fig6
