# The paper's robot figure (fig:robotres, "Scores on real robot uArm, reacher, environment step=100k, batch
# size=512"), on the MuJoCo twin: SAC-NoAug, SAC-Aug(100), DrQ, CURL and ELo-SAC with the weights it found on
# cheetah-run (tab:elodmc, preset elo-sac); 10 seeds; 100k env steps; batch 512; the robot table's changes to the
# DMControl hyperparameters (tab:hyrw): frame stack 1, action repeat 1; two 100x100 views, 200-step episodes,
# sparse reward. For a GPU host:
#   sslrl bench --suite paper-robot --set-train device=cuda --workers 4
#   sslrl report --grid runs/paper-robot        # curves.png: return against env steps, IQM over seeds, 95 % band
# Cost (an estimate from bench_gpu.py's projection, not measured: no GPU was available): every run is 100k agent
# steps, each one twin step (two 100 px renders), one act and one batch-512 update, summed without overlap
# (benchmarks/bench_gpu.py: robot_projection). With the H100 targets of the GPU issue (update 10 ms SAC-Aug(100),
# NoAug and DrQ; 30 ms ELo-SAC, CURL taken as ELo's upper bound) and ~2 ms per twin step and ~1 ms per act, one
# seed takes 100k x 13 ms = 0.36 h (SAC-NoAug, SAC-Aug(100), DrQ) or 100k x 33 ms = 0.92 h (CURL, ELo-SAC): about
# 3 x 3.6 + 2 x 9.2 = 29 GPU-hours for the 50 runs. `make bench-gpu` on the host prints the measured projection
# (projected_paper_robot).
name: paper-robot
description: "The paper's robot figure on the twin: five agents, 100k env steps, batch 512, stack 1, repeat 1"
envs:
  - twin:reacher
agents: [sac-noaug, sac-aug-100, drq, curl, elo-sac]
train:
  steps: 100000
  frame_stack: 1
  action_repeat: 1
  eval_every: 10000
  eval_episodes: 10
  replay_capacity: 100000
agent:
  batch_size: 512
