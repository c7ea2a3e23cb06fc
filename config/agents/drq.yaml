# DrQ as the official code runs it (denisyarats/drq: config.yaml, drq.py, utils.py), which the paper ran
# ("We use the official implementations of DrQ"): 84 px render, replicate pad 4 and random crop back to 84 per
# sample; K = 2 target and M = 2 Q augmentations with the Q loss summed over the views (one MSE per view); one
# lr 1e-3 with Adam's default betas (0.9, 0.999) for actor, critic and temperature; the whole critic (Q heads
# and encoder) EMA'd with tau 0.01 every 2 updates; fc + LayerNorm + tanh encoder; orthogonal init of whole conv
# kernels; batch 512 (the DrQ README's setting for the paper's results). Seed steps 1000, init temperature 0.1
# and the other SAC fields are the defaults here too. drq-curl-base keeps the earlier variant.
inherit: sac-aug-100
description: "DrQ (official): 84 px, shift +-4, K=2, M=2 (summed), tanh, tau 0.01, alpha lr 1e-3"
render_size: 84
rl_aug: {kind: shift, pad: 4, out_size: 84}
ssl_aug: {kind: shift, pad: 4, out_size: 84}
drq_k: 2
drq_m: 2
drq_q_loss: sum
encoder: {tanh: true, conv_init: orthogonal}
encoder_tau: 0.01
critic_tau: 0.01
alpha_lr: 1.0e-3
alpha_beta: 0.9
actor_beta: 0.9
critic_beta: 0.9
batch_size: 512
