# ELo-SACv2 as the paper's Table tab:elodmc2 reads literally (headers CURL, DINO, Predict-FR-Balanced,
# Extract-AR-Balanced, AutoEncoder, RotationCLS; m1 = 88 online/RL view, m2 = 91 target/SSL view), on the
# project's common SAC-Aug(100) base. This table uses the same header template as tab:elodmc3, whose numbers the
# authors' top8.json shows to be in the code's loss order instead: see elo-sac-v2 for that reading.
inherit: sac-aug-100
description: "ELo-SACv2, literal reading of the paper's table (PredFR 18.7, Rot 2.2, DINO 0.27)"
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
