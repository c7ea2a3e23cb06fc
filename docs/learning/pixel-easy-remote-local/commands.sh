# SAC-Aug(100) on twin:reacher_easy with the actor and the learner apart (remote-local), the budget of
# docs/learning/pixel-easy (10k env steps, 1k seed steps, batch 32, alpha_lr 1e-3, 5 evaluation episodes every 1k,
# one torch thread), over an in-memory link that loses 5 % of the items and acks and duplicates 2 % of the items.
MUJOCO_GL=egl nohup .venv/bin/python benchmarks/bench_remote_learning.py --out runs/remote-easy \
  > runs/remote-easy.log 2>&1 &
