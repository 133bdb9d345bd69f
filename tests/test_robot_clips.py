"""The clips as the Gen3 plays them (motion.arm = "gen3"): the clip's hammer, the arm's own links."""

import numpy as np
import pytest

from hmamp.learn import presets
from hmamp.learn.train import make_runner
from hmamp.motion.clip import FEATURE_ROLE_INDEX, ROLES, reference_clips
from hmamp.motion.dataset import clip_features
from hmamp.motion.features import amp_features
from hmamp.sim.env import NAIL_HEAD_Z, EnvConfig, HammerEnv
from hmamp.sim.robot_clips import ROLE_SITES, gen3_clip, gen3_clips
from hmamp.sim.scene import KEYPOINT_SITES
from hmamp.sim.start_poses import tool_pitch


@pytest.fixture(scope="module")
def model():
    return HammerEnv(EnvConfig(num_envs=1, threads=1)).model


@pytest.fixture(scope="module")
def clip():
    return reference_clips([])[0]  # the built-in synthetic swing


def test_the_arm_follows_the_clips_hammer_with_its_own_links(model, clip):
    played, error = gen3_clip(model, clip, 0.7, NAIL_HEAD_Z)
    assert played.num_frames == clip.num_frames and played.frame_duration == clip.frame_duration
    assert error < 0.02  # m: the head moves as the clip's
    np.testing.assert_allclose(played.head_path_to_strike(), clip.head_path_to_strike(), atol=0.02)
    human, arm = clip_features(clip, clip.frame_duration), clip_features(played, played.frame_duration)
    np.testing.assert_allclose(tool_pitch(arm[:, 6:9]), tool_pitch(human[:, 6:9]), atol=np.radians(5))
    # the arm's columns are the robot's: the upper arm is the Gen3's shoulder -> elbow link
    links = np.linalg.norm(played.keypoints[:, 2] - played.keypoints[:, 0], axis=1)
    np.testing.assert_allclose(links, links[0], atol=1e-6)  # a rigid link, whatever the pose
    assert not np.allclose(arm[:, 0:3], human[:, 0:3], atol=0.1)


def test_the_clip_roles_take_the_sites_the_env_reads_as_feature_roles():
    assert [ROLE_SITES[ROLES[i]] for i in FEATURE_ROLE_INDEX] == list(KEYPOINT_SITES)


def test_clips_out_of_reach_are_left_out_or_refused(model, clip):
    played = gen3_clips(model, EnvConfig(), [clip])
    assert 1 <= len(played) <= 4
    assert sum(p.weight for p in played) == pytest.approx(clip.weight)
    far = clip.__class__(clip.name, clip.frame_duration, clip.keypoints * 4.0)  # a giant's swing
    with pytest.raises(ValueError, match="cannot follow"):
        gen3_clips(model, EnvConfig(), [far])


def test_a_gen3_run_judges_the_arm_against_the_arms_own_clips(tmp_path):
    cfg = presets.quick()
    cfg.motion.arm = "gen3"
    runner = make_runner(cfg, tmp_path, progress=False)
    assert all("Gen3" in name for name in runner.style.motion.names)
    ref = runner.style.motion.windows[:, -1]  # the reference frames
    starts = amp_features(runner.env.keypoints(), runner.env.targets())
    # the upper arm of the reference is a Gen3 link, not the retargeted person's vertical hip -> elbow
    assert float(ref[:, 2].mean()) < 0.95
    assert np.isfinite(starts).all()
