# Polach creep-force parameter sets of the paper, eqs. (12)-(14).
# mu0 [-]: friction at zero creep velocity; A [-] = mu_inf/mu0; B [s/m];
# KA, KS [-]: shape coefficients of eq. (12).
dry:   {mu0: 0.5,  A: 0.4,  B: 0.6,  KA: 250.0, KS: 100.0}   # Fig. 4, dry rails
fig5:  {mu0: 0.1,  A: 0.6,  B: 0.4,  KA: 250.0, KS: 100.0}   # Fig. 5, phase portrait
fig6:  {mu0: 0.1,  A: 0.4,  B: 0.6,  KA: 250.0, KS: 100.0}   # Fig. 6, nominal slippery
fig7:  {mu0: 0.15, A: 0.15, B: 0.95, KA: 250.0, KS: 100.0}   # Fig. 7, critical slippery
# rail conditions for track files (config/tracks/): illustrative values inside the
# usual ranges (wet 0.15-0.25, leaves 0.05-0.1, oil/grease < 0.05), not measurements
wet:    {mu0: 0.2,  A: 0.4,  B: 0.6,  KA: 250.0, KS: 100.0}
leaves: {mu0: 0.08, A: 0.3,  B: 0.8,  KA: 250.0, KS: 100.0}
oil:    {mu0: 0.05, A: 0.4,  B: 0.6,  KA: 250.0, KS: 100.0}
