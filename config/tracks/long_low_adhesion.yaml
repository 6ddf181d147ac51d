# A long low-adhesion stop from 160 km/h: leaves over the whole braking distance,
# oil over a short stretch in it.
name: long_low_adhesion
segments:
  - {from: 0.0, condition: leaves}
  - {from: 1200.0, condition: oil}
  - {from: 1350.0, condition: leaves, transition: 30.0}
