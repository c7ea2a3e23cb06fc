# Longer-RAD (no SSL loss, for reference): RAD for the environment steps of the pre-training variants.
inherit: _base
description: "Longer-RAD: RAD for collect_steps + online_steps (matched environment steps)"
mode: longer
ssl_agent: rad
