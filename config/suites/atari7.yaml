# The seven Atari games of the paper (Atari-100k protocol: 400k frames = 100k agent steps at frameskip 4),
# for the Rainbow presets. Learning starts after 1600 agent steps (the paper's table); 84x84 frames.
# Evaluation runs once at the end: 10 full games every 10k steps would dominate the run time.
name: atari7
description: "Seven Atari games of the paper (tab:Atari), 400k frames, Data-Efficient Rainbow protocol"
envs:
  - atari:assault
  - atari:battle_zone
  - atari:demon_attack
  - atari:frostbite
  - atari:jamesbond
  - atari:kangaroo
  - atari:pong
train:
  steps: 400000
  seed_steps: 1600
  image_size: 84
  replay_capacity: 100000
  eval_every: 400000
  eval_episodes: 10
