# SAC+AE on augmented input (random crop 100->84); SAC+AE keeps its tanh encoder.
inherit: sac-aug-100
description: "SAC+AE: reconstruction of augmented views, RAE regularisation, tanh encoder"
encoder: {tanh: true}
ssl:
  - {name: ae, weight: 1.0}
