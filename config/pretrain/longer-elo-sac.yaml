# Longer-ELo-SAC: joint learning with ELo-SAC for the environment steps of its pre-training variants (data + online).
inherit: _base
description: "Longer-ELo-SAC: joint learning for collect_steps + online_steps (matched environment steps)"
mode: longer
ssl_agent: elo-sac
