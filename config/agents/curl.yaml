# CURL as the ELo code runs its CURL head: one SSL Adam step on the encoder per update (ssl_encoder_steps 1).
# The original CURL code steps the encoder twice (curl-original).
inherit: sac-aug-100
description: "CURL: contrastive bilinear InfoNCE with a momentum key encoder"
ssl:
  - {name: curl, weight: 1.0}
