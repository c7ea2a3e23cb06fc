# The authors' ELo-SAC code (LostXine/elo-sac, elo_sac.py, utils.py, eval-backbone512.sh), shared by the ELo-SACv2
# and v3 presets that run it. Not a preset itself (the leading underscore hides it from `sslrl agents`).
# - Frames render at 116 px (every ELo script passes --pre_transform_image_size 116); each view centre-crops to its
#   m and random-crops to 84 with torchvision's RandomCrop on the batch: one offset per batch (per_batch).
# - Heads: RotationCLS Linear(50, 50) (hidden = encoder_feature_dim); Predict-FR's action embedding
#   Linear(|A|, 256) (hidden_dim // 4); Predict-FR and Extract-AR hidden 1024 (the defaults here).
inherit: sac-aug-100
render_size: 116
rl_aug: {kind: crop, per_batch: true}
ssl_aug: {kind: crop, per_batch: true}
