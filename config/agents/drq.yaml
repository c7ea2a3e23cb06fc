# DrQ: random shift (replicate pad 4, crop back to 84), K=2 target and M=2 Q augmentations, tanh encoder.
inherit: sac-aug-100
description: "DrQ: random shift +-4 px, K=2, M=2, tanh"
rl_aug: {kind: shift, pad: 4, out_size: 84}
ssl_aug: {kind: shift, pad: 4, out_size: 84}
drq_k: 2
drq_m: 2
encoder: {tanh: true}
