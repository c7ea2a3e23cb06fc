# Pretrain-Random-DINO: as Pretrain-DINO, with the pre-training bag collected by a uniform random policy.
inherit: pretrain-dino
description: "Pretrain-Random-DINO: SSL-only encoder on random-policy data, then online SAC-Aug(100)"
data: random
