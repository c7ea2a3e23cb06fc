# Longer-DINO: joint learning with DINO for the environment steps of its pre-training variants (data + online).
inherit: _base
description: "Longer-DINO: joint learning for collect_steps + online_steps (matched environment steps)"
mode: longer
ssl_agent: dino
