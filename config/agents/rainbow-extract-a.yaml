inherit: eff-rainbow
description: "Extract-Action on Eff.-Rainbow: a_t from (s_t, s_t+n)"
ssl:
  - {name: extract-a, weight: 1.0}
