env:
  num_envs: 128
  episode_steps: 152
  control_dt: 0.02
  timestep: 0.002
  gains: tracking
  speed_limits: true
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
  action_scale: 0.5
  action_clip: 10.0
  knock_force: 20.0
  w_force: 100.0
  force_budget_steps: 50
  distance_reward: dense
  reward_gamma: 0.99
  start_near_nail: 0.0
  start_height:
  - 0.03
  - 0.25
  w_distance: 0.5
  force_scale: 500.0
  w_torque: 0.0
  w_action_rate: 0.0
  w_termination: 0.0
  threads: 0
ppo:
  actor_hidden_dims:
  - 512
  - 256
  - 128
  critic_hidden_dims:
  - 512
  - 256
  - 128
  activation: elu
  obs_normalization: true
  init_std: 0.5
  min_std: 0.05
  max_std: 2.0
  num_learning_epochs: 4
  num_mini_batches: 2
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.005
  learning_rate: 0.0005
  max_grad_norm: 1.0
  use_clipped_value_loss: false
  schedule: fixed
  desired_kl: 0.01
amp:
  history: 5
  features: tool
  hidden_dims:
  - 1024
  - 512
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
num_iterations: 2000
num_steps_per_env: 24
save_interval: 50
seed: 0
goal_weight: 0.6
style_weight: 1.0
style_ramp_start: 500
style_ramp_iterations: 150
reward_dt_scale: false
motions:
- ../shared/datasets/hammer_motions
device: cpu
torch_threads: 0
