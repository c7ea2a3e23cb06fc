inherit: eff-rainbow
description: "Predict-FR-Balanced on Eff.-Rainbow"
ssl:
  - {name: predict-fr-balanced, weight: 1.0}
