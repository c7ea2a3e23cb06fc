inherit: eff-rainbow
description: "RotationCLS on Eff.-Rainbow"
ssl:
  - {name: rotation-cls, weight: 1.0}
