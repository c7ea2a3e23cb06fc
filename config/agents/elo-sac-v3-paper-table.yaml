# ELo-SACv3 as the paper's Table tab:elodmc3 reads literally (headers CURL, DINO, Predict-FR-Balanced,
# Extract-AR-Balanced, AutoEncoder, RotationCLS). This is NOT what the authors ran: their released
# server/top8.json (the README's "combination reported in the paper") holds the same six numbers in the code's loss
# order [CURL, DINO, AE, PredFR, ExtAR, Rot] (elo_sac.py's EloCombo), so the table printed code-ordered values
# under a header template in another order. `elo-sac-v3` is the released combination; this preset keeps the
# literal reading (ExtAR 1.27, AE 0.019, PredFR 0.001) for comparison, on the project's common SAC-Aug(100) base.
inherit: sac-aug-100
description: "ELo-SACv3, literal reading of the paper's table (not the authors' run: see elo-sac-v3)"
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
