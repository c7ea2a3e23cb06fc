inherit: sac-aug-100
description: "Predict-FR: (s, a) -> s', r (per-element average)"
ssl:
  - {name: predict-fr, weight: 1.0}
