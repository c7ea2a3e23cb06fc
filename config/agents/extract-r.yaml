inherit: sac-aug-100
description: "Extract-R: (s, s') -> r"
ssl:
  - {name: extract-r, weight: 1.0}
