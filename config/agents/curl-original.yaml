# CURL with the original code's optimiser layout (MishaLaskin/curl): the encoder sits in encoder_optimizer and in
# cpc_optimizer, both stepped on the CURL loss, so it takes two Adam steps per update (CURL issues #20, #28).
# `curl` keeps one step (ssl_encoder_steps 1, the default), as the authors' ELo code and every other SSL preset
# here do, so the SSL losses are compared under the same optimisation.
inherit: curl
description: "CURL with two encoder steps per update (the original code's two optimisers)"
ssl_encoder_steps: 2
