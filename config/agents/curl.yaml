inherit: sac-aug-100
description: "CURL: contrastive bilinear InfoNCE with a momentum key encoder"
ssl:
  - {name: curl, weight: 1.0}
