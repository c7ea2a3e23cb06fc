inherit: eff-rainbow
description: "BYOL on Eff.-Rainbow: projector + predictor vs momentum projector"
ssl:
  - {name: byol, weight: 1.0}
