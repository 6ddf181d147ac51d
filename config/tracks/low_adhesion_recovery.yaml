# A low-adhesion stretch (leaves) with the adhesion recovering gradually to wet,
# then dry rail.
name: low_adhesion_recovery
segments:
  - {from: 0.0, condition: wet}
  - {from: 80.0, condition: leaves, transition: 20.0}
  - {from: 300.0, condition: wet, transition: 150.0}
  - {from: 700.0, condition: dry, transition: 100.0}
