inherit: eff-rainbow
description: "Predict-Reward on Eff.-Rainbow: n-step return from (s_t, a_t)"
ssl:
  - {name: predict-r, weight: 1.0}
