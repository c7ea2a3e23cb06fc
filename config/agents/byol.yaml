inherit: sac-aug-100
description: "BYOL: projector + predictor vs momentum projector"
ssl:
  - {name: byol, weight: 1.0}
