inherit: sac-aug-100
description: "CURL on [representation, Q1, Q2]"
ssl:
  - {name: curl-w-critic, weight: 1.0}
