inherit: drq
description: "DrQ with random crop 88->84 instead of the shift"
rl_aug: {kind: crop, magnitude: 88, out_size: 84}
ssl_aug: {kind: crop, magnitude: 88, out_size: 84}
