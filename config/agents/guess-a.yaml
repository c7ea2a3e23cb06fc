inherit: sac-aug-100
description: "Guess-A: (s, r) -> a"
ssl:
  - {name: guess-a, weight: 1.0}
