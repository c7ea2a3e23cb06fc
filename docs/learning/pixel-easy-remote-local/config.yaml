train:
  env: twin:reacher_easy
  seed: 0
  steps: 10000
  seed_steps: 1000
  replay_capacity: 100000
  image_size: null
  frame_stack: null
  action_repeat: null
  fast_render: true
  env_kwargs: {}
  eval_every: 1000
  first_eval: 0
  eval_episodes: 5
  checkpoint_every: 10000
  checkpoint_every_s: 600.0
  log_every: 1000
  device: auto
  num_threads: 1
  deterministic: false
  save_buffer: true
  init_encoder: null
  fault_retries: 5
  fault_backoff_s: 2.0
agent:
  name: sac-aug-100
  description: SAC, random crop 100->84 (base of every SSL agent)
  algo: sac
  encoder:
    arch: conv
    num_layers: 4
    num_filters: 32
    feature_dim: 50
    tanh: false
    extra_layers: 0
    extra_dim: 128
    conv_init: delta-orthogonal
  rl_aug:
    kind: crop
    magnitude: 100
    out_size: 84
    pad: 4
    per_batch: false
    centre: floor
  ssl_aug:
    kind: crop
    magnitude: 100
    out_size: 84
    pad: 4
    per_batch: false
    centre: floor
  hidden_dim: 1024
  discount: 0.99
  init_temperature: 0.1
  alpha_lr: 0.001
  alpha_beta: 0.5
  actor_lr: 0.001
  actor_beta: 0.9
  actor_log_std_min: -10.0
  actor_log_std_max: 2.0
  actor_update_freq: 2
  critic_lr: 0.001
  critic_beta: 0.9
  critic_tau: 0.01
  encoder_tau: 0.05
  critic_target_update_freq: 2
  batch_size: 32
  drq_k: 1
  drq_m: 1
  drq_q_loss: mean
  seed_steps: null
  render_size: null
  ssl: []
  ssl_weight_scale: linear
  ssl_lr: 0.001
  ssl_beta: 0.9
  ssl_encoder_steps: 1
  separation: A
  rainbow:
    atoms: 51
    v_min: -10.0
    v_max: 10.0
    n_step: 20
    priority_exponent: 0.5
    priority_weight: 0.4
    priority_weight_steps: 98400
    target_update: 2000
    noisy_std: 0.1
    hidden_dim: 256
    lr: 0.0001
    adam_eps: 0.00015
    max_grad_norm: 10.0
    reward_clip: 1.0
    replay_frequency: 1
    momentum_tau: 0.001
    rl_augment: false
    aug_crop: 80
    aug_pad: 4
    aug_per_sample: true
    ssl_coeff: null
    eval_epsilon: 0.001
    uniform_seed_actions: false
env:
  name: twin:reacher_easy
  obs_shape:
  - 6
  - 100
  - 100
  frame_stack: 1
  action_repeat: 1
  action_space:
    kind: box
    shape:
    - 3
split: remote-local
