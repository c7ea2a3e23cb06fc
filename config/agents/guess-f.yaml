inherit: sac-aug-100
description: "Guess-F: (s, r) -> s'"
ssl:
  - {name: guess-f, weight: 1.0}
