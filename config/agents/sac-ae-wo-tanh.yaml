inherit: sac-ae
description: "SAC+AE without its tanh (tanh ablation)"
encoder: {tanh: false}
