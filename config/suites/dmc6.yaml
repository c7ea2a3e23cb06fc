# The paper's six DMControl tasks (Table tab:DMC), in the table's column order. 100k environment steps,
# 10 evaluation episodes (tab:hydmc); action repeats come from config/envs/dmc.yaml.
name: dmc6
description: "Six DMControl tasks of tab:DMC, 100k env steps"
envs:
  - dmc:ball_in_cup-catch
  - dmc:cartpole-swingup
  - dmc:cheetah-run
  - dmc:finger-spin
  - dmc:reacher-easy
  - dmc:walker-walk
train:
  steps: 100000
  eval_every: 10000
  eval_episodes: 10
# DrQ at 100k steps (Yarats et al. 2021), the normaliser of the ELo-SACv3 objective.
reference_scores:
  dmc:ball_in_cup-catch: 913
  dmc:cartpole-swingup: 759
  dmc:cheetah-run: 344
  dmc:finger-spin: 901
  dmc:reacher-easy: 601
  dmc:walker-walk: 612
