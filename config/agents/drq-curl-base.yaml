# DrQ's augmentation and K/M averaging on the CURL/ELo SAC base of the other presets (what `drq` was before it
# became the official DrQ): encoder EMA 0.05, temperature Adam lr 1e-4 betas (0.5, 0.999), a centre 84 of a 100 px
# render before the shift, delta-orthogonal conv init, the Q loss averaged over the M views.
inherit: sac-aug-100
description: "DrQ shift +-4 px, K=2, M=2, tanh, on the CURL SAC base (not the official DrQ: see drq)"
rl_aug: {kind: shift, pad: 4, out_size: 84}
ssl_aug: {kind: shift, pad: 4, out_size: 84}
drq_k: 2
drq_m: 2
encoder: {tanh: true}
