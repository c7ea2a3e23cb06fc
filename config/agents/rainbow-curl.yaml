inherit: eff-rainbow
description: "CURL on Eff.-Rainbow: bilinear InfoNCE, momentum key encoder"
ssl:
  - {name: curl, weight: 1.0}
