# Data-efficient Rainbow on Atari (paper, Table tab:hyatari; n-step 20 as in the authors' code). All the
# Rainbow hyperparameters are the RainbowConfig defaults; batch size and discount are shared AgentConfig fields.
description: "Eff.-Rainbow: data-efficient Rainbow, no augmentation, no SSL"
algo: rainbow
batch_size: 32
discount: 0.99
# Learning starts after 1600 agent steps (the paper's table, the authors' learn_start); the noisy network acts from
# the first step (rainbow.uniform_seed_actions false), and training episodes end at a lost life while evaluation
# plays whole games (config/envs/atari.yaml).
seed_steps: 1600
# Rainbow never reads the SAC views (its Atari pipeline is rainbow.aug_*): declared as no-crop views so that
# checks written for SAC crops (a magnitude of 100 against 84 px Atari frames) have nothing to refuse.
rl_aug: {kind: none, magnitude: null, out_size: 84}
ssl_aug: {kind: none, magnitude: null, out_size: 84}
