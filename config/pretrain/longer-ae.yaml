# Longer-AE: joint learning with AE for the environment steps of its pre-training variants (data + online).
inherit: _base
description: "Longer-AE: joint learning for collect_steps + online_steps (matched environment steps)"
mode: longer
ssl_agent: sac-ae
