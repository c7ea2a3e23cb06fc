# Pretrain-AE: encoder trained with AE's SSL loss only on a bag collected by SAC-Aug(100), then online SAC-Aug(100).
inherit: _base
description: "Pretrain-AE: SSL-only encoder on SAC-Aug(100) data, then online SAC-Aug(100)"
mode: pretrain
ssl_agent: sac-ae
data: sac-aug-100
