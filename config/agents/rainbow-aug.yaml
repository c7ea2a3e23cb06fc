inherit: eff-rainbow
description: "Rainbow-Aug: the Rainbow loss reads augmented frames (crop 80, pad 88, crop 84)"
rainbow: {rl_augment: true}
