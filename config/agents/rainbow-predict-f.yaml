inherit: eff-rainbow
description: "Predict-Future on Eff.-Rainbow: z(s_t+n) from (s_t, a_t)"
ssl:
  - {name: predict-f, weight: 1.0}
