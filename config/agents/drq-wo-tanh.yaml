inherit: drq
description: "DrQ without its tanh (tanh ablation)"
encoder: {tanh: false}
