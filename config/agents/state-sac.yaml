# State SAC: SAC on a low-dimensional state vector (no encoder, no augmentation, no SSL), for envs that give one:
# the twin reacher with `--env-arg obs_mode=state` (tip and cube xyz). It shows the robot task is learnable and
# guards it in CI (tests/sim_twin/test_reacher_learnable.py). pytorch_sac's DMControl state defaults (one Adam
# learning rate 1e-4 for actor, critic and temperature; batch 1024; tau 0.005; actor every update) with the
# CURL-style log-std range [-10, 2] of the pixel presets. The encoder and augmentation fields are unused.
description: "state SAC (no pixels), e.g. the twin reacher with --env-arg obs_mode=state"
algo: state-sac
hidden_dim: 1024
batch_size: 1024
actor_lr: 1.0e-4
critic_lr: 1.0e-4
alpha_lr: 1.0e-4
critic_tau: 0.005
actor_update_freq: 1
critic_target_update_freq: 2
actor_log_std_min: -10.0
actor_log_std_max: 2.0
