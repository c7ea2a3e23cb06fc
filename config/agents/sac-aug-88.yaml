inherit: sac-aug-100
description: "SAC, centre crop 88 then random crop 84"
rl_aug: {magnitude: 88}
ssl_aug: {magnitude: 88}
