# The paper's Table tab:harder (Scores on two harder tasks in DMControl), 
# transcribed from its LaTeX source.
# iqm and std are the printed 'IQM ± std' over seeds (sample std); relative_score the printed last
# column. Agents are keyed by this project's preset names; paper_name is the row label.
table: tab:harder
caption: Scores on two harder tasks in DMControl
suite: dmc-hard
steps: 100000
seeds: 10
batch_size: 512
envs: ['dmc:hopper-hop', 'dmc:reacher-hard']
agents:
  sac-noaug:
    paper_name: SAC-NoAug
    relative_score: -2.543
    scores:
      dmc:hopper-hop: {iqm: 0.033, std: 0.4}
      dmc:reacher-hard: {iqm: 3.1, std: 39.7}
  sac-aug-88:
    paper_name: SAC-Aug(88)
    relative_score: 0.191
    scores:
      dmc:hopper-hop: {iqm: 0.048, std: 0.4}
      dmc:reacher-hard: {iqm: 210.733, std: 190.9}
  sac-aug-100:
    paper_name: SAC-Aug(100)
    relative_score: 0.634
    scores:
      dmc:hopper-hop: {iqm: 0.024, std: 0.4}
      dmc:reacher-hard: {iqm: 262.4, std: 140.4}
  rad:
    paper_name: RAD
    relative_score: -0.112
    scores:
      dmc:hopper-hop: {iqm: 0.038, std: 0.9}
      dmc:reacher-hard: {iqm: 193.1, std: 186.1}
  drq:
    paper_name: DrQ
    relative_score: 4.017
    scores:
      dmc:hopper-hop: {iqm: 0.424, std: 1.4}
      dmc:reacher-hard: {iqm: 258.95, std: 205.6}
  curl:
    paper_name: CURL
    relative_score: -0.765
    scores:
      dmc:hopper-hop: {iqm: 0.076, std: 0.4}
      dmc:reacher-hard: {iqm: 115.5, std: 116.4}
  byol:
    paper_name: BYOL
    relative_score: -2.025
    scores:
      dmc:hopper-hop: {iqm: 0.025, std: 0.1}
      dmc:reacher-hard: {iqm: 49.725, std: 126.1}
  dino:
    paper_name: DINO
    relative_score: 1.789
    scores:
      dmc:hopper-hop: {iqm: 0.25, std: 0.5}
      dmc:reacher-hard: {iqm: 200.333, std: 178.9}
  rotation-cls:
    paper_name: RotationCLS
    relative_score: 0.036
    scores:
      dmc:hopper-hop: {iqm: 0.031, std: 0.1}
      dmc:reacher-hard: {iqm: 210.05, std: 117.3}
  sac-ae:
    paper_name: SAC+AE
    relative_score: -0.579
    scores:
      dmc:hopper-hop: {iqm: 0.061, std: 0.4}
      dmc:reacher-hard: {iqm: 140.567, std: 185.1}
  elo-sac:
    paper_name: ELo-SAC
    relative_score: -0.845
    scores:
      dmc:hopper-hop: {iqm: 0.116, std: 0.3}
      dmc:reacher-hard: {iqm: 81.592, std: 53.7}
  elo-sac-v2:
    paper_name: ELo-SACv2
    relative_score: 0.314
    scores:
      dmc:hopper-hop: {iqm: 0.147, std: 0.6}
      dmc:reacher-hard: {iqm: 152.858, std: 70.8}
  elo-sac-v3:
    paper_name: ELo-SACv3
    relative_score: -0.112
    scores:
      dmc:hopper-hop: {iqm: 0.177, std: 0.4}
      dmc:reacher-hard: {iqm: 98.208, std: 78.7}
