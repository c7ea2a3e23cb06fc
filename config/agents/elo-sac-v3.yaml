# ELo-SACv3 (paper, Table "Optimal parameters that ELo-SACv3 found in six DMControl environments"):
# log10 weights as printed in the paper; DINO at -4.0 is off. The authors' released server/top8.json
# assigns the same numbers to other columns: see elo-sac-v3-top8.
inherit: sac-aug-100
description: "ELo-SACv3: searched log10 weights (6 tasks), m1=88, m2=89 (paper table)"
rl_aug: {kind: crop, magnitude: 88}
ssl_aug: {kind: crop, magnitude: 89}
ssl_weight_scale: log10
ssl:
  - {name: curl, weight: -2.304}
  - {name: dino, weight: -4.0}
  - {name: predict-fr-balanced, weight: -2.989}
  - {name: extract-ar-balanced, weight: 0.103}
  - {name: ae, weight: -1.722}
  - {name: rotation-cls, weight: -3.481}
