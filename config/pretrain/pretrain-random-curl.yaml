# Pretrain-Random-CURL: as Pretrain-CURL, with the pre-training bag collected by a uniform random policy.
inherit: pretrain-curl
description: "Pretrain-Random-CURL: SSL-only encoder on random-policy data, then online SAC-Aug(100)"
data: random
