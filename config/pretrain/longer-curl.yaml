# Longer-CURL: joint learning with CURL for the environment steps of its pre-training variants (data + online).
inherit: _base
description: "Longer-CURL: joint learning for collect_steps + online_steps (matched environment steps)"
mode: longer
ssl_agent: curl
