# Pixel SAC on the twin's reacher_easy, the paper's robot text (two 100x100 views, frame stack 1, action repeat 1,
# sparse reward), on a 2-core CPU: SAC-Aug(100) and SAC-NoAug side by side, one torch thread each.
COMMON="--env twin:reacher_easy --seed 0 --steps 10000 --seed-steps 1000 --batch-size 32 --eval-every 1000 \
 --eval-episodes 5 --fast-render --threads 1 --checkpoint-every 10000 --set alpha_lr=0.001"
for agent in sac-aug-100 sac-noaug; do
  MUJOCO_GL=egl nohup .venv/bin/sslrl train --agent $agent $COMMON --out runs/pixel-easy/$agent \
    > runs/pixel-easy/$agent.log 2>&1 &
done
