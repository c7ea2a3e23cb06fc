inherit: sac-aug-100
description: "Predict-FR-Balanced"
ssl:
  - {name: predict-fr-balanced, weight: 1.0}
