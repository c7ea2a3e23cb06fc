inherit: eff-rainbow
description: "Extract-Reward on Eff.-Rainbow: n-step return from (s_t, s_t+n)"
ssl:
  - {name: extract-r, weight: 1.0}
