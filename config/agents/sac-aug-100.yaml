# SAC-Aug(100): pixel SAC with a random crop from the 100x100 render to 84x84 (the paper's base for every
# SSL agent). All other fields are the paper's DMControl table (AgentConfig defaults).
description: "SAC, random crop 100->84 (base of every SSL agent)"
rl_aug: {kind: crop, magnitude: 100, out_size: 84}
ssl_aug: {kind: crop, magnitude: 100, out_size: 84}
