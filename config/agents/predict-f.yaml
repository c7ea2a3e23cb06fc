inherit: sac-aug-100
description: "Predict-F: (s, a) -> s'"
ssl:
  - {name: predict-f, weight: 1.0}
