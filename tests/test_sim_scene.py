"""The MJCF scene: compiles, matches its generator, holds the home pose under gravity."""

import mujoco
import numpy as np

from hmamp.sim import gen3
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv
from hmamp.sim.scene import KEYPOINT_SITES
from hmamp.tasks.hammer.scene import ASSET, load_model, scene_xml


def test_model_compiles_with_named_parts():
    m = load_model()
    assert m.nu == 21 and m.na == 7 and m.nq == 8
    for s in KEYPOINT_SITES + ("nail_head", "ee"):
        assert m.site(s).id >= 0
    assert abs(m.body_subtreemass[m.body("hammer").id] - 0.6) < 1e-9
    assert abs(m.body_mass[m.body("gripper").id] - gen3.GRIPPER_MASS) < 1e-9
    assert np.allclose(m.jnt_actfrcrange[:7, 1], gen3.TORQUE_LIMIT)
    assert m.opt.timestep == 0.002


def test_shipped_xml_is_the_generated_one():
    from hmamp.tasks.wall_nail import scene as wall

    assert ASSET.read_text() == scene_xml()
    assert wall.ASSET.read_text() == wall.scene_xml()


def test_home_pose_is_collision_free_and_face_down_above_nail():
    m = load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    assert d.ncon == 0
    rise = d.site("head").xpos[2] - d.site("nail_head").xpos[2]
    assert 0.25 < rise < 0.30
    face_normal = -d.site_xmat[m.site("head").id].reshape(3, 3)[:, 2]
    assert face_normal[2] < -0.99


def test_home_pose_held_under_gravity_3s():
    env = HammerEnv(EnvConfig(num_envs=2, threads=1, randomize=True, obs_noise=False), seed=3)
    head0 = env.keypoints()[:, 6].copy()
    worst = 0.0
    for _ in range(150):
        _, _, term, trunc, info = env.step(np.zeros((2, 7), np.float32))
        assert not (term | trunc).any()
        worst = max(worst, float(np.linalg.norm(info["keypoints"][:, 6] - head0, axis=1).max()))
    assert worst < 0.01, worst
