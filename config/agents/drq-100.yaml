inherit: drq
description: "DrQ with random crop 100->84 instead of the shift"
rl_aug: {kind: crop, magnitude: 100, out_size: 84}
ssl_aug: {kind: crop, magnitude: 100, out_size: 84}
