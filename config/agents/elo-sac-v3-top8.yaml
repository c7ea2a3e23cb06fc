# ELo-SACv3 as released in the authors' code (server/top8.json, "the combination reported in the paper"):
# the code's loss order is [CURL, DINO, AE, PredFR, ExtAR, Rot], so AE gets -2.989, Predict-FR 0.103 and
# Extract-AR -1.722; its m1 = 89 is the SSL view and m2 = 88 the RL view.
inherit: sac-aug-100
description: "ELo-SACv3 weights of the authors' top8.json (code's column order)"
rl_aug: {kind: crop, magnitude: 88}
ssl_aug: {kind: crop, magnitude: 89}
ssl_weight_scale: log10
ssl:
  - {name: curl, weight: -2.304}
  - {name: dino, weight: -4.0}
  - {name: ae, weight: -2.989}
  - {name: predict-fr-balanced, weight: 0.103}
  - {name: extract-ar-balanced, weight: -1.722}
  - {name: rotation-cls, weight: -3.481}
