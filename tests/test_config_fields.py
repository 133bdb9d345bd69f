"""Every config field is one a preset or a documented user option uses: the list below is the
whole config, each field is documented in its class's docstring, and docs/CONFIG.md gives each
one's default, the presets that change it and, where none does, when a user would."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.learn.config import TrainConfig
from hmamp.learn.presets import PRESETS
from hmamp.learn.train import load_config

FIELDS = {
    "": ["env", "ppo", "motion", "amp", "bc", "look", "num_iterations", "num_steps_per_env", "save_interval", "seed",
         "goal_weight", "style_weight", "style_payout", "reward_dt_scale", "init_from", "device", "torch_threads"],
    "env": ["task", "num_envs", "episode_steps", "control_dt", "timestep", "gains", "arm", "randomize",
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


def leaves(d: dict, prefix: str = ""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


DEFAULTS = dict(leaves(config_io.to_dict(TrainConfig())))
PRESET_VALUES = {name: dict(leaves(config_io.to_dict(make()))) for name, make in PRESETS.items()}
ROW = re.compile(r"^\| `([\w.]+)` \| `(.*)` \| (.*) \| (.*) \|$")


def config_page_rows() -> dict[str, tuple[str, str, str]]:
    rows: dict[str, tuple[str, str, str]] = {}
    for line in (Path(__file__).resolve().parents[1] / "docs" / "CONFIG.md").read_text().splitlines():
        m = ROW.match(line)
        if m:
            assert m[1] not in rows, f"docs/CONFIG.md lists {m[1]} twice"
            rows[m[1]] = (m[2], m[3].strip(), m[4].strip())
    return rows


def test_the_config_page_gives_every_option_its_default_presets_and_use():
    rows = config_page_rows()
    assert sorted(rows) == sorted(DEFAULTS), f"docs/CONFIG.md: missing {set(DEFAULTS) - set(rows)}, stale {set(rows) - set(DEFAULTS)}"
    for key, value in DEFAULTS.items():
        default, presets, use = rows[key]
        assert default == repr(value), f"docs/CONFIG.md: {key} default {default}, the code's {value!r}"
        changed = ", ".join(f"`{n}` {v[key]!r}" for n, v in PRESET_VALUES.items() if v[key] != value)
        assert presets == changed, f"docs/CONFIG.md: {key} presets {presets!r}, the code's {changed!r}"
        assert changed or use, f"docs/CONFIG.md: {key}: no preset changes it, so say when a user would"


def test_no_reward_weight_is_zero_everywhere():
    weights = [k for k in DEFAULTS if k.rsplit(".", 1)[-1].startswith("w_") or k.endswith("_weight")]
    assert len(weights) >= 5
    dead = [k for k in weights if DEFAULTS[k] == 0 and all(v[k] == 0 for v in PRESET_VALUES.values())]
    assert not dead, f"weighted 0 by the default and every preset, yet computed: {dead}"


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
