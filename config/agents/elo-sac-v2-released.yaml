# The global best of the only ELo-SACv2 artefact the authors released (branch v2, save_server/evol_rl.npy, a PSO
# state after 15-16 generations; fitness: cheetah-run IQM 435.97 over 5 seeds x 20 episodes). Decoded with the
# server's rule (clip to [0, 1], m = int(84 + 32 u), log10 w = -4 + 8 u) in its dimension order
# [m1 SSL, m2 RL, CURL, DINO, AE, PredFR, ExtAR, Rot]. Nearly plain SAC: three tiny weights, the rest off.
# It is also what the v2 branch's eval-client.py would train if started on the released state: it asks the
# server's /get_eval, which returns this global best.
inherit: _elo-sac-code
description: "ELo-SACv2 global best of the released evol_rl.npy: DINO 1.7e-4, PredFR 3.2e-4, Rot 1.0e-4"
rl_aug: {magnitude: 87}
ssl_aug: {magnitude: 86}
ssl_weight_scale: log10
ssl:
  - {name: curl, weight: -4.0}
  - {name: dino, weight: -3.769}
  - {name: ae, weight: -4.0}
  - {name: predict-fr-balanced, weight: -3.497, params: {embed_dim: 256}}
  - {name: extract-ar-balanced, weight: -4.0}
  - {name: rotation-cls, weight: -3.993, params: {hidden_dim: 50}}
