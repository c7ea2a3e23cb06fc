inherit: sac-aug-100
description: "Guess-AF: (s, r) -> a, s' (per-element average)"
ssl:
  - {name: guess-af, weight: 1.0}
