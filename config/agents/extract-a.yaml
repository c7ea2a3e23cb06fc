inherit: sac-aug-100
description: "Extract-A: (s, s') -> a"
ssl:
  - {name: extract-a, weight: 1.0}
