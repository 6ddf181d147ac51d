# Uncertain rail conditions for the controller design, eqs. (16)-(18), and the
# operating range: each entry is [min, max]. Contains the paper's Fig. 6
# (mu0 0.1, A 0.4, B 0.6) and Fig. 7 (0.15, 0.15, 0.95) conditions.
mu0: [0.1, 0.15]     # -
A: [0.15, 0.4]       # - (mu_inf / mu0)
B: [0.6, 0.95]       # s/m
k: [0.9, 1.1]        # - normal-force factor (pitching)
s0: [0.1, 0.4]       # - |creepage| of the operating point (>= 0.1 where eq. 15 holds)
v: [0.8333, 40.0]    # m/s: from the 3 km/h cut-off to 144 km/h
