# Longer-SAC-Aug(100) (no SSL loss, for reference): SAC-Aug(100) for the environment steps of the pre-training variants.
inherit: _base
description: "Longer-SAC-Aug(100): SAC-Aug(100) for collect_steps + online_steps (matched environment steps)"
mode: longer
ssl_agent: sac-aug-100
