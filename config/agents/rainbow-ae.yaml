inherit: eff-rainbow
description: "Rainbow+AE: reconstruction of augmented views"
ssl:
  - {name: ae, weight: 1.0}
