env:
  task: hammer
  num_envs: 256
  episode_steps: 152
  control_dt: 0.02
  timestep: 0.002
  gains: tracking
  arm: gen3
  randomize: true
  friction_range:
  - 0.5
  - 1.25
  gain_scale_range:
  - 0.9
  - 1.1
  obs_noise: true
  noise_pos: 0.01
  noise_joint: 0.02
  nail_x:
  - 0.45
  - 0.75
  nail_y:
  - -0.2
  - 0.2
  action_mode: cartesian
  action_scale: 0.5
  head_speed: 1.0
  turn_rate: 2.0
  null_gain: 1.0
  action_clip: 10.0
  knock_force: 20.0
  max_blows: 1
  clear_height: 0.05
  w_force: 200.0
  force_scale: 500.0
  force_budget_steps: 150
  strike_after_steps: 75
  reward_gamma: 0.99
  w_distance: 1.0
  w_aim: 1.0
  aim_scale: 0.02
  start_pose_fraction: 0.5
  start_pose_velocity: true
  start_pose_pitch: clip
  threads: 1
  backend: cpu
ppo:
  actor_hidden_dims:
  - 256
  - 128
  - 64
  critic_hidden_dims:
  - 256
  - 128
  - 64
  activation: elu
  obs_normalization: true
  init_std: 0.5
  min_std: 0.05
  max_std: 2.0
  noise_correlation: 0.9
  num_learning_epochs: 4
  num_mini_batches: 2
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.005
  learning_rate: 0.0005
  critic_learning_rate: 0.0
  max_grad_norm: 1.0
  use_clipped_value_loss: false
  schedule: fixed
  desired_kl: 0.01
  style_share: 0.5
motion:
  clips:
  - ../shared/datasets/hammer_motions
  history: 10
  features: all
  time_scale: 5.0
  upswing_height: 0.0
  speed_cap: 0.0
amp:
  hidden_dims:
  - 512
  - 256
  activation: elu
  normalize_inputs: true
  learning_rate: 2.0e-05
  weight_decay_trunk: 0.0001
  weight_decay_head: 0.01
  grad_penalty: 40.0
  num_updates: 1
  batch_size: 512
  replay_size: 100000
  gamma_d: 0.25
  pad_reference: true
  max_margin: 1.3
bc:
  steps: 0
  episodes: 256
  learning_rate: 0.001
  gain: 5.0
  fade_steps: 20
  noise: 0.3
  critic_iterations: 20
  anchor_steps: 0
  anchor_learning_rate: 2.0e-05
look:
  every: 50
  trials: 50
  seed: 1
  warn_after_steps: 8300000
num_iterations: 800
num_steps_per_env: 24
save_interval: 50
seed: 4
goal_weight: 0.6
style_weight: 2.0
style_payout: beat
reward_dt_scale: false
init_from: ''
device: cpu
torch_threads: 1
