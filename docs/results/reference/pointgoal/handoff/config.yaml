preset: pointgoal
budget: full
frames: 1250000
seed: 0
device: cpu
env:
  domain: apartment
  task: pointgoal
  scenes: null
  split: train
  task_kwargs: {}
  environment_kwargs: null
  num_envs: 16
  num_workers: null
  start_method: null
  step_timeout: null
  max_episode_length: 500
runner:
  num_steps_per_env: 150
  max_iterations: 521
  save_interval: 25
  log_interval: 10
  obs_groups: null
  logger: tensorboard
  check_for_nan: true
  algorithm:
    class_name: mjav.rl.ppo:SegmentPPO
    share_cnn_encoders: true
    num_learning_epochs: 4
    num_mini_batches: 4
    clip_param: 0.1
    gamma: 0.99
    lam: 0.95
    value_loss_coef: 0.5
    entropy_coef: 0.02
    learning_rate: 0.00025
    max_grad_norm: 0.5
    optimizer: adam
    use_clipped_value_loss: true
    schedule: fixed
    desired_kl: null
  actor:
    class_name: mjav.rl.models:MultimodalRecurrentPolicy
    encoder_dim: 512
    rnn_type: gru
    rnn_hidden_dim: 512
    rnn_num_layers: 1
    depth_max: 10.0
    encoder_precision: auto
    pointgoal_encoding: polar_log
    encoders: null
    distribution_cfg:
      class_name: mjav.rl.distributions:CategoricalDistribution
      initial_probs: null
  critic:
    class_name: mjav.rl.models:SharedTrunkCritic
optimizer:
  betas:
  - 0.9
  - 0.999
  eps: 1.0e-05
constraint: null
depth_penalty_ramp: null
threads:
  act: null
  update: null
