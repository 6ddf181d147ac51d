# A low-adhesion stretch (leaves) with the adhesion recovering gradually to wet,
# then dry rail. The leaves are conditioned: every wheel that slides over them
# removes 30 % of what is left (the model: sdbm_ros/core/track.py), so the
# trailing wheels of a vehicle brake on cleaner rail than the leading one.
name: low_adhesion_recovery
segments:
  - {from: 0.0, condition: wet}
  - {from: 80.0, condition: leaves, transition: 20.0,
     conditioning: {per_pass: 0.3, min_creepage: 0.05, cleans_to: wet}}
  - {from: 300.0, condition: wet, transition: 150.0}
  - {from: 700.0, condition: dry, transition: 100.0}
