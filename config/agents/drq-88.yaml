# DrQ(88) of the paper: the official DrQ with its shift replaced by a random crop 88 -> 84; frames render at
# 100 px and are centre-cropped to 88 first, as for SAC-Aug(88).
inherit: drq
description: "DrQ with random crop 88->84 instead of the shift"
render_size: 100
rl_aug: {kind: crop, magnitude: 88, out_size: 84}
ssl_aug: {kind: crop, magnitude: 88, out_size: 84}
