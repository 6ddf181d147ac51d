# A sudden drop from dry to low adhesion (leaves) while braking, the case WSP
# test runs start with; the wet rail after it comes in gradually.
name: sudden_drop
segments:                               # positions along the line [m]
  - {from: 0.0, condition: dry}
  - {from: 120.0, condition: leaves}    # sudden: the leading wheel meets it first
  - {from: 420.0, condition: wet, transition: 60.0}
