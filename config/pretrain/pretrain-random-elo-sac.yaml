# Pretrain-Random-ELo-SAC: as Pretrain-ELo-SAC, with the pre-training bag collected by a uniform random policy.
inherit: pretrain-elo-sac
description: "Pretrain-Random-ELo-SAC: SSL-only encoder on random-policy data, then online SAC-Aug(100)"
data: random
