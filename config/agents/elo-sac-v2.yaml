# ELo-SACv2 (paper, Table "Optimal parameters that ELo-SACv2 found in cheetah run"): log10 weights,
# x <= -4 switches a loss off.
inherit: sac-aug-100
description: "ELo-SACv2: searched log10 weights (cheetah-run), m1=88, m2=91"
rl_aug: {kind: crop, magnitude: 88}
ssl_aug: {kind: crop, magnitude: 91}
ssl_weight_scale: log10
ssl:
  - {name: curl, weight: -3.309}
  - {name: dino, weight: -0.562}
  - {name: predict-fr-balanced, weight: 1.272}
  - {name: extract-ar-balanced, weight: -0.772}
  - {name: ae, weight: -3.904}
  - {name: rotation-cls, weight: 0.344}
