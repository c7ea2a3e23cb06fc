inherit: sac-aug-100
description: "Guess-AF-Balanced"
ssl:
  - {name: guess-af-balanced, weight: 1.0}
