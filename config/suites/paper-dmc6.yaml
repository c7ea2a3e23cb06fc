# The paper's DMControl grid (tab:DMC, fig:dmcbox) for a GPU host: the six tasks in the table's column order,
# 100k environment steps, batch 512, 10 evaluation episodes every 10k steps; run it with --seeds 10 (the default).
# Render sizes are each preset's own (116 px for the ELo-SAC presets, 84 for DrQ, 100 otherwise); the report
# compares with the paper's numbers:
#   sslrl bench --suite paper-dmc6 --agents sac-aug-100,drq,curl,elo-sac-v3 --set-train device=cuda --workers 4
#   sslrl report --grid runs/paper-dmc6 --against paper
# Cost (an estimate, not measured here: no GPU host was available): per agent and seed the six tasks take
# 12.5k + 3 x 25k + 2 x 50k = 187.5k updates and as many env steps; at ~10 ms per batch-512 update plus ~2 ms
# per rendered step on one modern GPU that is ~0.6 GPU-hours for SAC-Aug(100) (SSL agents ~1-2x that), so
# ~6 GPU-hours per agent for 10 seeds and ~150-250 GPU-hours for all 29 rows of tab:DMC. benchmarks/bench_core.py
# measures the update time on the host at hand; multiply by 187.5k x 10 per agent.
name: paper-dmc6
description: "The paper's DMControl grid: six tasks, 100k env steps, batch 512 (run with --seeds 10)"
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
  replay_capacity: 100000
agent:
  batch_size: 512
# DrQ at 100k steps (Yarats et al. 2021), the normaliser of the ELo-SACv3 objective.
reference_scores:
  dmc:ball_in_cup-catch: 913
  dmc:cartpole-swingup: 759
  dmc:cheetah-run: 344
  dmc:finger-spin: 901
  dmc:reacher-easy: 601
  dmc:walker-walk: 612
