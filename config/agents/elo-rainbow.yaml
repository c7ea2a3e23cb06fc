# ELo-Rainbow (paper, Table tab:eloatari, searched on Frostbite): linear weights in [0, 10].
inherit: eff-rainbow
description: "ELo-Rainbow: searched linear weights (frostbite)"
ssl_weight_scale: linear
ssl:
  - {name: byol, weight: 0.250}
  - {name: predict-f, weight: 1.054}
  - {name: extract-r, weight: 2.280}
  - {name: ae, weight: 0.953}
  - {name: rotation-cls, weight: 0.591}
