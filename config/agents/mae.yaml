# SAC+MAE starts from augmented SAC+AE (tanh encoder) and masks 50% of the 4x4 patches.
inherit: sac-ae
description: "SAC+MAE: masked reconstruction, loss on masked patches"
ssl:
  - {name: mae, weight: 1.0}
