inherit: sac-aug-100
description: "SimSiam: stop-gradient siamese, no momentum"
ssl:
  - {name: simsiam, weight: 1.0}
