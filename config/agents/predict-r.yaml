inherit: sac-aug-100
description: "Predict-R: (s, a) -> r"
ssl:
  - {name: predict-r, weight: 1.0}
