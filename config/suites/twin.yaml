# The MuJoCo twin of the uArm reacher (paper, "Real-world Robot Experiments": 100k steps, 200-step episodes,
# two 100x100 cameras stacked on the channel axis, one frame, action repeat 1 from the twin's defaults).
name: twin
description: "Twin uArm reacher, 100k env steps"
envs:
  - twin:reacher
train:
  steps: 100000
  eval_every: 10000
  eval_episodes: 10
