# The paper's Figure fig:robotres ("Scores on real robot uArm, reacher, environment step=100k, batch size=512";
# ten seeds, hyperparameters of tab:hyrw). The figure's image is not in the paper's source: its numbers cannot be
# read, so this file holds what the text states about it (sec. "Real Robot Experiments"), as checkable claims.
figure: fig:robotres
env: twin:reacher
steps: 100000
seeds: 10
batch_size: 512
episode_return_range: [-0.2, 200]   # 200 steps of reward 1 (within the threshold) or -1e-3
scores: null                        # not legible: no numbers are published
claims:
  - {text: "the agent fails to learn an effective policy without any image augmentation", fails: [sac-noaug]}
  - {text: "SAC-Aug(100) was sufficient to outperform other methods including CURL and ELo-SAC",
     best: sac-aug-100, beats: [curl, elo-sac]}
  - {text: "SAC-Aug(100) performs even better than DrQ", best: sac-aug-100, beats: [drq]}
elo_sac_weights: tab:elodmc          # "ELo-SAC uses the optimal combination found in cheetah run"
