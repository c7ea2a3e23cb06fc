inherit: sac-aug-100
description: "CURL on [representation, actor output]"
ssl:
  - {name: curl-w-action, weight: 1.0}
