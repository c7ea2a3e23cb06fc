# The authors' ELo-SAC code (LostXine/elo-sac, elo_sac.py, utils.py, eval-backbone512.sh), shared by the ELo-SACv2
# and v3 presets that run it. Not a preset itself (the leading underscore hides it from `sslrl agents`).
# - Frames render at 116 px (every ELo script passes --pre_transform_image_size 116); each view centre-crops to its
#   m and random-crops to 84 with torchvision's RandomCrop on the batch: one offset per batch (per_batch).
# - The centre windows sit where the code puts them (centre: elo-buffer): its replay buffer stores each frame
#   centre-cropped to S = max(m1, m2) (offset floored), then CenterCrop(m) rounds (S - m) / 2 half to even. For
#   v3 (m1 = 89, m2 = 88, 116 px) the RL view's crops then start at rows/columns 13..17, as theirs do, not 14..18
#   (floor: one centre crop of the whole frame, offset (116 - 88) // 2 = 14). `--set rl_aug.centre=floor
#   --set ssl_aug.centre=floor` gives the plain centre window; views with m1 = m2 are the same either way.
# - Heads: RotationCLS Linear(50, 50) (hidden = encoder_feature_dim); Predict-FR's action embedding
#   Linear(|A|, 256) (hidden_dim // 4); Predict-FR and Extract-AR hidden 1024 (the defaults here).
inherit: sac-aug-100
render_size: 116
rl_aug: {kind: crop, per_batch: true, centre: elo-buffer}
ssl_aug: {kind: crop, per_batch: true, centre: elo-buffer}
