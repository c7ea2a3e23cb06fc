# Atari settings of the paper's table (tab:hyatari) and the authors' elo-rainbow / curl_rainbow env.py.
frame_size: 84            # grayscale frames, 84 x 84
frame_stack: 4
action_repeat: 4          # frameskip 4, max-pool over the last two frames
noop_max: 30              # random no-op starts: 0..29 no-ops (Kaixhin's random.randrange(30))
max_episode_frames: 108000
repeat_action_probability: 0.0   # no sticky actions
# The authors end a training episode at each lost life (Kaixhin's env, life_termination during training) and
# evaluate whole games. This switch is the training env's; the workspace's eval env always plays whole games
# (AtariGame.for_evaluation), whose scores are what the paper reports.
terminal_on_life_loss: true
paper_games: [assault, battle_zone, demon_attack, frostbite, jamesbond, kangaroo, pong]
