inherit: sac-aug-100
description: "RotationCLS: classify 0/90/180/270 rotations"
ssl:
  - {name: rotation-cls, weight: 1.0}
