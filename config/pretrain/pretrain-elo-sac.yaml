# Pretrain-ELo-SAC: encoder trained with ELo-SAC's SSL loss only on a bag collected by SAC-Aug(100), then online SAC-Aug(100).
inherit: _base
description: "Pretrain-ELo-SAC: SSL-only encoder on SAC-Aug(100) data, then online SAC-Aug(100)"
mode: pretrain
ssl_agent: elo-sac
data: sac-aug-100
