# ELo-SAC (paper, Table "Optimal parameters that ELo-SAC found in cheetah run"): linear weights in [0, 10].
# m1 (online view) is the RL crop, m2 (target view) the SSL crop.
inherit: sac-aug-100
description: "ELo-SAC: searched linear weights (cheetah-run), m1=87, m2=86"
rl_aug: {kind: crop, magnitude: 87}
ssl_aug: {kind: crop, magnitude: 86}
ssl_weight_scale: linear
ssl:
  - {name: curl, weight: 0.0}
  - {name: byol, weight: 0.288}
  - {name: predict-fr, weight: 0.628}
  - {name: extract-ar, weight: 0.0}
  - {name: ae, weight: 0.0}
  - {name: rotation-cls, weight: 0.009}
