"""Learning: AMP discriminator, PPO runner (rsl-rl-lib), configs and presets, checkpoints, exported policy."""
