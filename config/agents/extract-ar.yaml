inherit: sac-aug-100
description: "Extract-AR: (s, s') -> a, r (per-element average)"
ssl:
  - {name: extract-ar, weight: 1.0}
