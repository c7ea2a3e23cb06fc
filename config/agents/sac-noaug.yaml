inherit: sac-aug-100
description: "pixel SAC without augmentation (centre 84x84)"
rl_aug: {kind: none}
ssl_aug: {kind: none}
