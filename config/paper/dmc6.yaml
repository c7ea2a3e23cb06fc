# The paper's Table tab:DMC (Interquartile mean and standard deviation on six DMControl tasks), 
# transcribed from its LaTeX source.
# iqm and std are the printed 'IQM ± std' over seeds (sample std); relative_score the printed last
# column. Agents are keyed by this project's preset names; paper_name is the row label.
table: tab:DMC
caption: Interquartile mean and standard deviation on six DMControl tasks
suite: dmc6
steps: 100000
seeds: 10
batch_size: 512
envs: ['dmc:ball_in_cup-catch', 'dmc:cartpole-swingup', 'dmc:cheetah-run', 'dmc:finger-spin', 'dmc:reacher-easy', 'dmc:walker-walk']
agents:
  sac-noaug:
    paper_name: SAC-NoAug
    relative_score: -8.868
    scores:
      dmc:ball_in_cup-catch: {iqm: 71.4, std: 139.9}
      dmc:cartpole-swingup: {iqm: 224.8, std: 28.6}
      dmc:cheetah-run: {iqm: 120.9, std: 25.7}
      dmc:finger-spin: {iqm: 238.9, std: 172.6}
      dmc:reacher-easy: {iqm: 204.8, std: 131.8}
      dmc:walker-walk: {iqm: 99.6, std: 38.7}
  sac-aug-88:
    paper_name: SAC-Aug(88)
    relative_score: 0.16
    scores:
      dmc:ball_in_cup-catch: {iqm: 510.8, std: 187.4}
      dmc:cartpole-swingup: {iqm: 714.2, std: 113.9}
      dmc:cheetah-run: {iqm: 354.5, std: 68.7}
      dmc:finger-spin: {iqm: 771.2, std: 175.0}
      dmc:reacher-easy: {iqm: 347.9, std: 148.5}
      dmc:walker-walk: {iqm: 192.2, std: 165.0}
  sac-aug-100:
    paper_name: SAC-Aug(100)
    relative_score: 0.986
    scores:
      dmc:ball_in_cup-catch: {iqm: 541.4, std: 306.2}
      dmc:cartpole-swingup: {iqm: 563.4, std: 235.0}
      dmc:cheetah-run: {iqm: 172.1, std: 64.0}
      dmc:finger-spin: {iqm: 724.6, std: 154.9}
      dmc:reacher-easy: {iqm: 654.4, std: 222.1}
      dmc:walker-walk: {iqm: 422.1, std: 250.8}
  rad:
    paper_name: RAD
    relative_score: 5.31
    scores:
      dmc:ball_in_cup-catch: {iqm: 879.9, std: 82.0}
      dmc:cartpole-swingup: {iqm: 786.4, std: 95.1}
      dmc:cheetah-run: {iqm: 387.9, std: 81.3}
      dmc:finger-spin: {iqm: 910.4, std: 104.5}
      dmc:reacher-easy: {iqm: 508.8, std: 111.5}
      dmc:walker-walk: {iqm: 522.1, std: 95.5}
  drq:
    paper_name: DrQ
    relative_score: 6.028
    scores:
      dmc:ball_in_cup-catch: {iqm: 914.9, std: 21.2}
      dmc:cartpole-swingup: {iqm: 692.2, std: 222.9}
      dmc:cheetah-run: {iqm: 360.4, std: 67.7}
      dmc:finger-spin: {iqm: 935.6, std: 201.3}
      dmc:reacher-easy: {iqm: 713.7, std: 147.6}
      dmc:walker-walk: {iqm: 523.9, std: 182.2}
  drq-88:
    paper_name: DrQ(88)
    relative_score: 0.154
    scores:
      dmc:ball_in_cup-catch: {iqm: 762.5, std: 139.4}
      dmc:cartpole-swingup: {iqm: 508.2, std: 161.2}
      dmc:cheetah-run: {iqm: 331.7, std: 80.5}
      dmc:finger-spin: {iqm: 877.6, std: 93.2}
      dmc:reacher-easy: {iqm: 395.5, std: 161.0}
      dmc:walker-walk: {iqm: 119.2, std: 160.5}
  drq-100:
    paper_name: DrQ(100)
    relative_score: 3.898
    scores:
      dmc:ball_in_cup-catch: {iqm: 907.6, std: 102.9}
      dmc:cartpole-swingup: {iqm: 675.5, std: 131.1}
      dmc:cheetah-run: {iqm: 318.8, std: 54.2}
      dmc:finger-spin: {iqm: 940.0, std: 127.2}
      dmc:reacher-easy: {iqm: 627.0, std: 233.0}
      dmc:walker-walk: {iqm: 302.9, std: 295.8}
  curl:
    paper_name: CURL
    relative_score: 1.128
    scores:
      dmc:ball_in_cup-catch: {iqm: 730.0, std: 179.4}
      dmc:cartpole-swingup: {iqm: 471.5, std: 89.9}
      dmc:cheetah-run: {iqm: 215.1, std: 57.3}
      dmc:finger-spin: {iqm: 717.8, std: 136.5}
      dmc:reacher-easy: {iqm: 569.8, std: 179.4}
      dmc:walker-walk: {iqm: 442.6, std: 87.1}
  curl-w-action:
    paper_name: CURL-w-Action
    relative_score: 1.452
    scores:
      dmc:ball_in_cup-catch: {iqm: 888.4, std: 179.5}
      dmc:cartpole-swingup: {iqm: 537.8, std: 189.9}
      dmc:cheetah-run: {iqm: 247.7, std: 72.7}
      dmc:finger-spin: {iqm: 604.2, std: 79.3}
      dmc:reacher-easy: {iqm: 521.3, std: 211.0}
      dmc:walker-walk: {iqm: 439.9, std: 67.8}
  curl-w-critic:
    paper_name: CURL-w-Critic
    relative_score: 1.32
    scores:
      dmc:ball_in_cup-catch: {iqm: 690.9, std: 328.8}
      dmc:cartpole-swingup: {iqm: 603.8, std: 156.4}
      dmc:cheetah-run: {iqm: 233.7, std: 44.3}
      dmc:finger-spin: {iqm: 657.0, std: 127.1}
      dmc:reacher-easy: {iqm: 536.3, std: 208.8}
      dmc:walker-walk: {iqm: 443.0, std: 157.9}
  byol:
    paper_name: BYOL
    relative_score: -1.594
    scores:
      dmc:ball_in_cup-catch: {iqm: 667.7, std: 281.2}
      dmc:cartpole-swingup: {iqm: 507.2, std: 221.7}
      dmc:cheetah-run: {iqm: 70.7, std: 44.3}
      dmc:finger-spin: {iqm: 547.3, std: 185.6}
      dmc:reacher-easy: {iqm: 403.7, std: 183.7}
      dmc:walker-walk: {iqm: 449.0, std: 153.5}
  dino:
    paper_name: DINO
    relative_score: 3.957
    scores:
      dmc:ball_in_cup-catch: {iqm: 916.9, std: 65.7}
      dmc:cartpole-swingup: {iqm: 686.0, std: 152.2}
      dmc:cheetah-run: {iqm: 198.3, std: 79.3}
      dmc:finger-spin: {iqm: 923.1, std: 124.4}
      dmc:reacher-easy: {iqm: 686.2, std: 198.2}
      dmc:walker-walk: {iqm: 414.6, std: 162.4}
  simsiam:
    paper_name: SimSiam
    relative_score: -12.537
    scores:
      dmc:ball_in_cup-catch: {iqm: 82.6, std: 86.7}
      dmc:cartpole-swingup: {iqm: 67.4, std: 68.6}
      dmc:cheetah-run: {iqm: 0.7, std: 0.3}
      dmc:finger-spin: {iqm: 7.6, std: 179.4}
      dmc:reacher-easy: {iqm: 72.3, std: 71.1}
      dmc:walker-walk: {iqm: 34.1, std: 24.0}
  rotation-cls:
    paper_name: RotationCLS
    relative_score: -0.718
    scores:
      dmc:ball_in_cup-catch: {iqm: 157.9, std: 212.1}
      dmc:cartpole-swingup: {iqm: 336.4, std: 220.1}
      dmc:cheetah-run: {iqm: 209.7, std: 44.7}
      dmc:finger-spin: {iqm: 801.9, std: 139.7}
      dmc:reacher-easy: {iqm: 540.3, std: 163.7}
      dmc:walker-walk: {iqm: 537.0, std: 170.3}
  shuffle-cls:
    paper_name: ShuffleCLS
    relative_score: -11.701
    scores:
      dmc:ball_in_cup-catch: {iqm: 112.2, std: 101.9}
      dmc:cartpole-swingup: {iqm: 28.8, std: 28.4}
      dmc:cheetah-run: {iqm: 0.9, std: 0.4}
      dmc:finger-spin: {iqm: 53.0, std: 162.8}
      dmc:reacher-easy: {iqm: 108.3, std: 55.4}
      dmc:walker-walk: {iqm: 127.3, std: 98.9}
  sac-ae:
    paper_name: SAC+AE
    relative_score: 0.566
    scores:
      dmc:ball_in_cup-catch: {iqm: 616.1, std: 169.9}
      dmc:cartpole-swingup: {iqm: 388.8, std: 130.1}
      dmc:cheetah-run: {iqm: 291.8, std: 59.8}
      dmc:finger-spin: {iqm: 799.0, std: 138.9}
      dmc:reacher-easy: {iqm: 481.3, std: 130.4}
      dmc:walker-walk: {iqm: 402.6, std: 161.5}
  mae:
    paper_name: MAE
    relative_score: -1.635
    scores:
      dmc:ball_in_cup-catch: {iqm: 251.1, std: 231.1}
      dmc:cartpole-swingup: {iqm: 372.8, std: 76.1}
      dmc:cheetah-run: {iqm: 282.0, std: 62.3}
      dmc:finger-spin: {iqm: 669.5, std: 112.8}
      dmc:reacher-easy: {iqm: 336.9, std: 170.1}
      dmc:walker-walk: {iqm: 489.7, std: 49.4}
  extract-a:
    paper_name: Extract-Action
    relative_score: 2.297
    scores:
      dmc:ball_in_cup-catch: {iqm: 871.0, std: 298.6}
      dmc:cartpole-swingup: {iqm: 493.9, std: 162.7}
      dmc:cheetah-run: {iqm: 172.3, std: 65.5}
      dmc:finger-spin: {iqm: 870.4, std: 108.1}
      dmc:reacher-easy: {iqm: 578.3, std: 144.4}
      dmc:walker-walk: {iqm: 484.8, std: 70.5}
  extract-r:
    paper_name: Extract-Reward
    relative_score: 3.266
    scores:
      dmc:ball_in_cup-catch: {iqm: 598.2, std: 306.2}
      dmc:cartpole-swingup: {iqm: 469.8, std: 218.7}
      dmc:cheetah-run: {iqm: 302.1, std: 89.9}
      dmc:finger-spin: {iqm: 828.7, std: 115.3}
      dmc:reacher-easy: {iqm: 753.2, std: 155.5}
      dmc:walker-walk: {iqm: 522.2, std: 130.5}
  guess-a:
    paper_name: Guess-Action
    relative_score: 0.813
    scores:
      dmc:ball_in_cup-catch: {iqm: 724.6, std: 265.3}
      dmc:cartpole-swingup: {iqm: 495.7, std: 121.4}
      dmc:cheetah-run: {iqm: 204.6, std: 26.2}
      dmc:finger-spin: {iqm: 669.9, std: 116.8}
      dmc:reacher-easy: {iqm: 578.8, std: 161.1}
      dmc:walker-walk: {iqm: 410.6, std: 91.1}
  guess-f:
    paper_name: Guess-Future
    relative_score: -7.318
    scores:
      dmc:ball_in_cup-catch: {iqm: 82.4, std: 87.1}
      dmc:cartpole-swingup: {iqm: 146.6, std: 178.0}
      dmc:cheetah-run: {iqm: 0.7, std: 0.4}
      dmc:finger-spin: {iqm: 786.5, std: 117.8}
      dmc:reacher-easy: {iqm: 323.4, std: 229.2}
      dmc:walker-walk: {iqm: 74.1, std: 73.6}
  predict-f:
    paper_name: Predict-Future
    relative_score: -6.201
    scores:
      dmc:ball_in_cup-catch: {iqm: 121.5, std: 186.9}
      dmc:cartpole-swingup: {iqm: 252.7, std: 219.9}
      dmc:cheetah-run: {iqm: 0.7, std: 0.3}
      dmc:finger-spin: {iqm: 796.7, std: 166.7}
      dmc:reacher-easy: {iqm: 365.3, std: 235.2}
      dmc:walker-walk: {iqm: 112.7, std: 137.4}
  predict-r:
    paper_name: Predict-Reward
    relative_score: 3.826
    scores:
      dmc:ball_in_cup-catch: {iqm: 672.8, std: 260.3}
      dmc:cartpole-swingup: {iqm: 517.8, std: 215.6}
      dmc:cheetah-run: {iqm: 279.1, std: 71.9}
      dmc:finger-spin: {iqm: 837.6, std: 264.6}
      dmc:reacher-easy: {iqm: 796.2, std: 143.5}
      dmc:walker-walk: {iqm: 520.1, std: 218.1}
  extract-ar:
    paper_name: Extract-AR
    relative_score: 3.042
    scores:
      dmc:ball_in_cup-catch: {iqm: 822.2, std: 240.5}
      dmc:cartpole-swingup: {iqm: 592.9, std: 124.7}
      dmc:cheetah-run: {iqm: 225.8, std: 60.7}
      dmc:finger-spin: {iqm: 783.0, std: 112.0}
      dmc:reacher-easy: {iqm: 678.7, std: 181.3}
      dmc:walker-walk: {iqm: 458.4, std: 148.9}
  guess-af:
    paper_name: Guess-AF
    relative_score: -3.421
    scores:
      dmc:ball_in_cup-catch: {iqm: 329.8, std: 298.4}
      dmc:cartpole-swingup: {iqm: 140.7, std: 144.0}
      dmc:cheetah-run: {iqm: 0.9, std: 22.8}
      dmc:finger-spin: {iqm: 880.0, std: 59.5}
      dmc:reacher-easy: {iqm: 382.9, std: 265.0}
      dmc:walker-walk: {iqm: 494.7, std: 112.7}
  predict-fr:
    paper_name: Predict-FR
    relative_score: 0.821
    scores:
      dmc:ball_in_cup-catch: {iqm: 750.3, std: 256.0}
      dmc:cartpole-swingup: {iqm: 723.2, std: 167.5}
      dmc:cheetah-run: {iqm: 12.4, std: 35.7}
      dmc:finger-spin: {iqm: 861.5, std: 49.2}
      dmc:reacher-easy: {iqm: 636.1, std: 201.4}
      dmc:walker-walk: {iqm: 270.0, std: 154.9}
  elo-sac:
    paper_name: ELo-SAC
    relative_score: 4.567
    scores:
      dmc:ball_in_cup-catch: {iqm: 831.3, std: 76.2}
      dmc:cartpole-swingup: {iqm: 798.7, std: 44.4}
      dmc:cheetah-run: {iqm: 354.0, std: 68.9}
      dmc:finger-spin: {iqm: 835.7, std: 151.2}
      dmc:reacher-easy: {iqm: 485.2, std: 171.5}
      dmc:walker-walk: {iqm: 532.1, std: 160.7}
  elo-sac-v2:
    paper_name: ELo-SACv2
    relative_score: 4.901
    scores:
      dmc:ball_in_cup-catch: {iqm: 864.6, std: 97.0}
      dmc:cartpole-swingup: {iqm: 679.8, std: 104.7}
      dmc:cheetah-run: {iqm: 414.0, std: 59.8}
      dmc:finger-spin: {iqm: 844.0, std: 166.4}
      dmc:reacher-easy: {iqm: 513.9, std: 95.5}
      dmc:walker-walk: {iqm: 555.4, std: 163.7}
  elo-sac-v3:
    paper_name: ELo-SACv3
    relative_score: 5.502
    scores:
      dmc:ball_in_cup-catch: {iqm: 851.0, std: 143.5}
      dmc:cartpole-swingup: {iqm: 612.6, std: 87.7}
      dmc:cheetah-run: {iqm: 313.9, std: 74.6}
      dmc:finger-spin: {iqm: 914.7, std: 143.4}
      dmc:reacher-easy: {iqm: 625.2, std: 94.5}
      dmc:walker-walk: {iqm: 697.4, std: 238.1}
