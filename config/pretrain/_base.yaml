# Shared by every configuration of the paper's pre-training table (Table "Comparison of the two frameworks"):
# 100k environment steps of pre-training data, then 100k online steps of SAC-Aug(100).
collect_steps: 100000
online_agent: sac-aug-100
online_steps: 100000
pretrain_updates: null   # matched: as many SSL updates as the online stage makes
