# ELo-SACv3 as the authors ran it: their released server/top8.json ("the combination reported in the paper",
# README) read through elo_sac.py's loss order [CURL, DINO, AE, PredFR, ExtAR, Rot]:
#   data = [89, 88, -2.304, -4.0, -2.989, 0.103, -1.722, -3.481] = [m1 (SSL view), m2 (RL view), log10 weights]
#   -> PredFR 1.27, ExtAR 0.019, AE 0.001, CURL 0.005, Rot 0.0003, DINO off.
# The paper's table prints the same numbers under other column headers: see elo-sac-v3-paper-table.
# Render 116, per-batch crops and the authors' head widths come from _elo-sac-code.
inherit: _elo-sac-code
description: "ELo-SACv3 as released (top8.json): PredFR 1.27, ExtAR 0.019, AE 1e-3, CURL 5e-3, Rot 3e-4; 116 px"
rl_aug: {magnitude: 88}
ssl_aug: {magnitude: 89}
ssl_weight_scale: log10
ssl:
  - {name: curl, weight: -2.304}
  - {name: dino, weight: -4.0}
  - {name: ae, weight: -2.989}
  - {name: predict-fr-balanced, weight: 0.103, params: {embed_dim: 256}}
  - {name: extract-ar-balanced, weight: -1.722}
  - {name: rotation-cls, weight: -3.481, params: {hidden_dim: 50}}
