# DrQ(100) of the paper: the official DrQ with its shift replaced by a random crop from 100 x 100 to 84 x 84
# (sec. "Comparison of method variants"), so frames render at 100 px as for SAC-Aug(100).
inherit: drq
description: "DrQ with random crop 100->84 instead of the shift"
render_size: 100
rl_aug: {kind: crop, magnitude: 100, out_size: 84}
ssl_aug: {kind: crop, magnitude: 100, out_size: 84}
