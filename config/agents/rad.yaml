# RAD's default augmentation: random translate of the 100x100 frame inside a 108x108 zero canvas
# (RAD uses crop on walker-walk: use sac-aug-100 there).
inherit: sac-aug-100
description: "RAD: random translate 100 -> 108 canvas"
rl_aug: {kind: translate, magnitude: 100, out_size: 108}
ssl_aug: {kind: translate, magnitude: 100, out_size: 108}
