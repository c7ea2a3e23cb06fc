# Pretrain-Random-AE: as Pretrain-AE, with the pre-training bag collected by a uniform random policy.
inherit: pretrain-ae
description: "Pretrain-Random-AE: SSL-only encoder on random-policy data, then online SAC-Aug(100)"
data: random
