inherit: sac-aug-100
description: "Extract-AR-Balanced: each target's loss averaged, then averaged"
ssl:
  - {name: extract-ar-balanced, weight: 1.0}
