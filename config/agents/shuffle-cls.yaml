inherit: sac-aug-100
description: "ShuffleCLS: was (s, s') swapped? (sees the action)"
ssl:
  - {name: shuffle-cls, weight: 1.0}
