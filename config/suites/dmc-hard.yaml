# The two harder DMControl tasks of the paper (Table tab:harder), 100k environment steps, action repeat 2.
name: dmc-hard
description: "Two harder DMControl tasks of tab:harder, 100k env steps"
envs:
  - dmc:hopper-hop
  - dmc:reacher-hard
train:
  steps: 100000
  eval_every: 10000
  eval_episodes: 10
