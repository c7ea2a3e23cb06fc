inherit: curl
description: "CURL with tanh after the encoder (tanh ablation)"
encoder: {tanh: true}
