inherit: sac-aug-100
description: "DINO: self-distillation with a centred momentum teacher"
ssl:
  - {name: dino, weight: 1.0}
