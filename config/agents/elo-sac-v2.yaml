# ELo-SACv2 read as the authors' code would have run the paper's Table tab:elodmc2: the v2 branch runs the same
# elo_sac.py (same blob as v3) with the same loss order [CURL, DINO, AE, PredFR, ExtAR, Rot], and the table shares
# tab:elodmc3's header template, whose numbers top8.json proves to be code-ordered. So AE gets 1.272, Predict-FR
# -0.772 and Extract-AR -3.904 (log10). m1 = 88 (RL view), m2 = 91 (SSL view), as the table's labels and v3's
# release agree on. Render 116 (the v2 scripts pass --pre_transform_image_size 116), per-batch crops, their heads.
#
# What the released artefacts say (checked): the v2 branch's only result file, save_server/evol_rl.npy, is a PSO
# state after 15-16 of the paper's 45 generations; its global best (cheetah IQM 436.0) is m1 86 (SSL), m2 87 (RL),
# DINO -3.769, PredFR -3.497, Rot -3.993, the rest off (elo-sac-v2-released). Neither reading of the table occurs
# among its 50 positions, 50 personal bests or its global best, so the table cannot be checked against a release:
# this reading is an inference from v3 (the literal one is elo-sac-v2-paper-table).
inherit: _elo-sac-code
description: "ELo-SACv2, the paper table in the code's loss order (AE 18.7, Rot 2.2, DINO 0.27); 116 px"
rl_aug: {magnitude: 88}
ssl_aug: {magnitude: 91}
ssl_weight_scale: log10
ssl:
  - {name: curl, weight: -3.309}
  - {name: dino, weight: -0.562}
  - {name: ae, weight: 1.272}
  - {name: predict-fr-balanced, weight: -0.772, params: {embed_dim: 256}}
  - {name: extract-ar-balanced, weight: -3.904}
  - {name: rotation-cls, weight: 0.344, params: {hidden_dim: 50}}
