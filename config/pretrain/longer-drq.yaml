# Longer-DrQ (no SSL loss, for reference): DrQ for the environment steps of the pre-training variants.
inherit: _base
description: "Longer-DrQ: DrQ for collect_steps + online_steps (matched environment steps)"
mode: longer
ssl_agent: drq
