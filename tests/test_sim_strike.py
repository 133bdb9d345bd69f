"""A scripted strike drives the nail; the same strike onto the table fails."""

import numpy as np

from hmamp.sim.env_config import EnvConfig

from hmamp.tasks.hammer.env import HammerEnv
from hmamp.tasks.hammer.scripted import scripted_strike_actions


def run_strike(aim_offset=None):
    env = HammerEnv(EnvConfig(num_envs=2, threads=2, randomize=False, obs_noise=False), seed=0)
    env.reset(placement=np.array([[0.6, 0.0], [0.52, 0.12]]))
    actions = scripted_strike_actions(env, speed=0.3, aim_offset=aim_offset)
    res = {"success": np.zeros(2, bool), "failure": np.zeros(2, bool), "peak": np.zeros(2), "depth": np.zeros(2),
           "impulse": np.zeros((2, 3)), "vmax_ratio": np.zeros(2), "force_reward": np.zeros(2),
           "contacts": {k: np.zeros(2, bool) for k in ("self", "table", "block")}}
    done = np.zeros(2, bool)
    for a in actions:
        _, _, term, trunc, info = env.step(a)
        live = ~done
        s = info["signals"]
        res["peak"][live] = np.maximum(res["peak"][live], s["peak_force"][live])
        res["depth"][live] = np.maximum(res["depth"][live], s["nail_depth"][live])
        res["impulse"][live] += s["impulse"][live]
        res["vmax_ratio"][live] = np.maximum(res["vmax_ratio"][live], (s["peak_qvel"][live] / env.velocity_limit).max(1))
        res["force_reward"][live] = np.maximum(res["force_reward"][live], info["reward_terms"]["force"][live])
        for k in ("success", "failure"):
            res[k][live] |= info[k][live]
        for k, hit in info["failure_contacts"].items():
            res["contacts"][k][live] |= hit[live]
        done |= term | trunc
        if done.all():
            break
    return res


def test_scripted_strike_drives_the_nail():
    r = run_strike()
    assert r["success"].all() and not r["failure"].any()
    assert not any(hit.any() for hit in r["contacts"].values())
    assert (r["peak"] > 100.0).all()  # N, far above the 20 N knock threshold
    assert (r["depth"] > 0.0).all()
    assert (r["impulse"][:, 2] < -0.3).all()  # N*s, downward on the nail
    assert (r["force_reward"] == 1e5).all()
    assert (r["vmax_ratio"] <= 1.05).all()


def test_strike_onto_table_fails():
    off = np.array([[0.0, 0.15, -0.07], [0.0, -0.15, -0.07]])  # aim at the table top beside the nail
    r = run_strike(aim_offset=off)
    assert r["failure"].all() and not r["success"].any()
    assert r["contacts"]["table"].all() and not r["contacts"]["self"].any()  # the head on the table top
    assert (r["peak"] == 0.0).all()
