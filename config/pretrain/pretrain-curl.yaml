# Pretrain-CURL: encoder trained with CURL's SSL loss only on a bag collected by SAC-Aug(100), then online SAC-Aug(100).
inherit: _base
description: "Pretrain-CURL: SSL-only encoder on SAC-Aug(100) data, then online SAC-Aug(100)"
mode: pretrain
ssl_agent: curl
data: sac-aug-100
