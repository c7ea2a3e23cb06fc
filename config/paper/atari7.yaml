# The paper's Table tab:Atari (Scores on Atari), 
# transcribed from its LaTeX source.
# iqm and std are the printed 'IQM ± std' over seeds (sample std); relative_score the printed last
# column. Agents are keyed by this project's preset names; paper_name is the row label.
table: tab:Atari
caption: Scores on Atari
suite: atari7
steps: 400000
seeds: 20
batch_size: 32
envs: ['atari:assault', 'atari:battle_zone', 'atari:demon_attack', 'atari:frostbite', 'atari:jamesbond', 'atari:kangaroo',
  'atari:pong']
agents:
  eff-rainbow:
    paper_name: Eff.-Rainbow
    relative_score: 2.065
    scores:
      atari:assault: {iqm: 506.8, std: 59.3}
      atari:battle_zone: {iqm: 14840.0, std: 6681.7}
      atari:demon_attack: {iqm: 519.3, std: 193.1}
      atari:frostbite: {iqm: 873.1, std: 834.8}
      atari:jamesbond: {iqm: 318.5, std: 92.7}
      atari:kangaroo: {iqm: 853.0, std: 1304.8}
      atari:pong: {iqm: -19.0, std: 2.4}
  rainbow-aug:
    paper_name: Rainbow-Aug
    relative_score: -2.223
    scores:
      atari:assault: {iqm: 459.7, std: 79.6}
      atari:battle_zone: {iqm: 4770.0, std: 4379.0}
      atari:demon_attack: {iqm: 870.3, std: 345.9}
      atari:frostbite: {iqm: 1469.7, std: 962.2}
      atari:jamesbond: {iqm: 317.0, std: 110.5}
      atari:kangaroo: {iqm: 619.0, std: 298.0}
      atari:pong: {iqm: -20.3, std: 0.5}
  rainbow-drq:
    paper_name: DrQ*
    relative_score: -0.29
    scores:
      atari:assault: {iqm: 503.7, std: 89.0}
      atari:battle_zone: {iqm: 7600.0, std: 6839.0}
      atari:demon_attack: {iqm: 891.2, std: 322.3}
      atari:frostbite: {iqm: 943.7, std: 913.2}
      atari:jamesbond: {iqm: 321.0, std: 91.6}
      atari:kangaroo: {iqm: 605.0, std: 462.0}
      atari:pong: {iqm: -19.9, std: 0.8}
  rainbow-curl:
    paper_name: CURL
    relative_score: -0.516
    scores:
      atari:assault: {iqm: 511.6, std: 107.3}
      atari:battle_zone: {iqm: 5100.0, std: 5530.2}
      atari:demon_attack: {iqm: 615.3, std: 240.4}
      atari:frostbite: {iqm: 928.3, std: 1018.5}
      atari:jamesbond: {iqm: 307.0, std: 219.8}
      atari:kangaroo: {iqm: 620.0, std: 300.8}
      atari:pong: {iqm: -18.1, std: 2.3}
  rainbow-byol:
    paper_name: BYOL
    relative_score: 1.877
    scores:
      atari:assault: {iqm: 514.6, std: 93.4}
      atari:battle_zone: {iqm: 9470.0, std: 4879.6}
      atari:demon_attack: {iqm: 418.4, std: 246.5}
      atari:frostbite: {iqm: 2111.5, std: 982.6}
      atari:jamesbond: {iqm: 291.5, std: 90.9}
      atari:kangaroo: {iqm: 740.0, std: 1573.6}
      atari:pong: {iqm: -18.5, std: 2.9}
  rainbow-rotation-cls:
    paper_name: RotationCLS
    relative_score: -2.647
    scores:
      atari:assault: {iqm: 427.1, std: 62.2}
      atari:battle_zone: {iqm: 12950.0, std: 5742.7}
      atari:demon_attack: {iqm: 401.0, std: 159.0}
      atari:frostbite: {iqm: 1591.9, std: 949.5}
      atari:jamesbond: {iqm: 285.5, std: 70.2}
      atari:kangaroo: {iqm: 892.0, std: 1674.2}
      atari:pong: {iqm: -19.3, std: 1.3}
  rainbow-ae:
    paper_name: Rainbow+AE
    relative_score: 4.815
    scores:
      atari:assault: {iqm: 485.2, std: 74.7}
      atari:battle_zone: {iqm: 14290.0, std: 5927.7}
      atari:demon_attack: {iqm: 528.8, std: 158.6}
      atari:frostbite: {iqm: 1272.5, std: 964.3}
      atari:jamesbond: {iqm: 320.5, std: 68.8}
      atari:kangaroo: {iqm: 1155.0, std: 1392.5}
      atari:pong: {iqm: -18.8, std: 2.3}
  rainbow-extract-a:
    paper_name: Extract-Action
    relative_score: -2.237
    scores:
      atari:assault: {iqm: 443.6, std: 72.8}
      atari:battle_zone: {iqm: 7370.0, std: 3797.5}
      atari:demon_attack: {iqm: 521.0, std: 126.6}
      atari:frostbite: {iqm: 1627.4, std: 874.5}
      atari:jamesbond: {iqm: 282.0, std: 56.1}
      atari:kangaroo: {iqm: 855.0, std: 612.3}
      atari:pong: {iqm: -18.7, std: 2.5}
  rainbow-extract-r:
    paper_name: Extract-Reward
    relative_score: 1.692
    scores:
      atari:assault: {iqm: 494.8, std: 63.7}
      atari:battle_zone: {iqm: 14420.0, std: 4901.0}
      atari:demon_attack: {iqm: 533.4, std: 224.1}
      atari:frostbite: {iqm: 1286.6, std: 1109.0}
      atari:jamesbond: {iqm: 294.5, std: 83.7}
      atari:kangaroo: {iqm: 804.0, std: 1001.0}
      atari:pong: {iqm: -18.4, std: 2.1}
  rainbow-predict-f:
    paper_name: Predict-Future
    relative_score: -1.796
    scores:
      atari:assault: {iqm: 509.5, std: 67.7}
      atari:battle_zone: {iqm: 10420.0, std: 5252.4}
      atari:demon_attack: {iqm: 452.1, std: 145.6}
      atari:frostbite: {iqm: 1144.5, std: 988.7}
      atari:jamesbond: {iqm: 295.0, std: 70.7}
      atari:kangaroo: {iqm: 733.0, std: 966.0}
      atari:pong: {iqm: -19.4, std: 2.1}
  rainbow-predict-r:
    paper_name: Predict-Reward
    relative_score: 0.135
    scores:
      atari:assault: {iqm: 485.6, std: 100.8}
      atari:battle_zone: {iqm: 11870.0, std: 4197.2}
      atari:demon_attack: {iqm: 547.9, std: 291.6}
      atari:frostbite: {iqm: 1155.9, std: 946.9}
      atari:jamesbond: {iqm: 304.0, std: 92.7}
      atari:kangaroo: {iqm: 908.0, std: 1718.9}
      atari:pong: {iqm: -19.4, std: 1.7}
  rainbow-predict-fr-balanced:
    paper_name: Predict-FR-Balanced
    relative_score: -0.508
    scores:
      atari:assault: {iqm: 485.7, std: 82.2}
      atari:battle_zone: {iqm: 14270.0, std: 4421.5}
      atari:demon_attack: {iqm: 495.8, std: 209.7}
      atari:frostbite: {iqm: 1359.1, std: 1029.2}
      atari:jamesbond: {iqm: 293.5, std: 146.8}
      atari:kangaroo: {iqm: 664.0, std: 1239.6}
      atari:pong: {iqm: -18.9, std: 1.3}
  elo-rainbow:
    paper_name: ELo-Rainbow
    relative_score: -0.369
    scores:
      atari:assault: {iqm: 493.1, std: 67.4}
      atari:battle_zone: {iqm: 11750.0, std: 4727.9}
      atari:demon_attack: {iqm: 623.4, std: 249.9}
      atari:frostbite: {iqm: 1027.6, std: 863.8}
      atari:jamesbond: {iqm: 297.5, std: 66.4}
      atari:kangaroo: {iqm: 795.0, std: 593.3}
      atari:pong: {iqm: -19.2, std: 2.3}
