# DrQ* (paper): DrQ's K=2 target / M=2 loss averaging with CURL's Atari augmentation instead of DrQ's shift.
inherit: eff-rainbow
description: "DrQ*: augmented Rainbow loss, K=2 targets and M=2 views averaged"
rainbow: {rl_augment: true}
drq_k: 2
drq_m: 2
