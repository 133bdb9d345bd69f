"""Every config field is one a preset, a benchmark or a documented user option uses: the list
below is the whole config, and each field is documented in its class's docstring."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest
import yaml

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.learn.config import TrainConfig
from hmamp.learn.train import load_config

FIELDS = {
    "": ["env", "ppo", "motion", "amp", "bc", "look", "num_iterations", "num_steps_per_env", "save_interval", "seed",
         "goal_weight", "style_weight", "style_payout", "reward_dt_scale", "init_from", "device", "torch_threads"],
    "env": ["num_envs", "episode_steps", "control_dt", "timestep", "gains", "arm", "randomize",
            "friction_range", "gain_scale_range", "obs_noise", "noise_pos", "noise_joint", "nail_x", "nail_y",
            "action_mode", "action_scale", "head_speed", "turn_rate", "null_gain", "action_clip", "knock_force",
            "max_blows", "clear_height",
            "w_force", "force_scale", "force_budget_steps", "strike_after_steps", "reward_gamma", "w_distance", "w_aim", "aim_scale",
            "start_pose_fraction", "start_pose_velocity", "start_pose_pitch",
            "threads", "backend"],
    "ppo": ["actor_hidden_dims", "critic_hidden_dims", "activation", "obs_normalization", "init_std", "min_std",
            "max_std", "noise_correlation", "num_learning_epochs", "num_mini_batches", "clip_param", "gamma", "lam",
            "value_loss_coef", "entropy_coef", "learning_rate", "critic_learning_rate", "max_grad_norm",
            "use_clipped_value_loss", "schedule", "desired_kl", "style_share"],
    "motion": ["clips", "history", "features", "time_scale", "upswing_height", "speed_cap"],
    "amp": ["hidden_dims", "activation", "normalize_inputs", "learning_rate", "weight_decay_trunk",
            "weight_decay_head", "grad_penalty", "num_updates", "batch_size", "replay_size", "gamma_d",
            "pad_reference", "max_margin"],
    "bc": ["steps", "episodes", "learning_rate", "gain", "fade_steps", "noise", "critic_iterations", "anchor_steps",
           "anchor_learning_rate"],
    "look": ["every", "trials", "seed", "warn_after_steps"],
}


def sections():
    cfg = TrainConfig()
    yield "", type(cfg)
    for f in dataclasses.fields(cfg):
        if dataclasses.is_dataclass(getattr(cfg, f.name)):
            yield f.name, type(getattr(cfg, f.name))


@pytest.mark.parametrize("section,cls", list(sections()))
def test_every_field_is_listed_and_documented(section, cls):
    names = [f.name for f in dataclasses.fields(cls)]
    assert names == FIELDS[section], f"{cls.__name__}: a field was added or removed; document it and list it here"
    doc = cls.__doc__ or ""
    undocumented = [n for n in names if f"    {n}:" not in doc]
    assert not undocumented, f"{cls.__name__} docstring lacks {undocumented}"


def test_a_config_from_before_the_pruning_is_refused_naming_the_field(tmp_path):
    data = config_io.to_dict(TrainConfig())
    data["style_ramp_start"] = 0
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(UserError, match="unknown option 'style_ramp_start'"):
        load_config(tmp_path / "config.yaml")


def test_import_hmamp_registers_the_gym_id_without_the_simulator():
    code = ("import sys, hmamp, gymnasium as gym; assert 'hmamp.sim' not in sys.modules and 'mujoco' not in sys.modules;"
            "env = gym.make('hmamp/Hammer-v0'); obs, _ = env.reset(seed=0); print(obs.shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "(37,)"
