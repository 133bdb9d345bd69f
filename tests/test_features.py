"""amp_features: known answers, invariances, batch shapes, and agreement with the published clips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hmamp.motion.clip import ANGLE_COLUMNS, authors_angles, load_clip
from hmamp.motion.features import FEATURE_DIM, FEATURE_ROLES, amp_features, strike_plane_rotation

from conftest import PUBLISHED_CLIPS as PUBLISHED  # noqa: E402
needs_published = pytest.mark.skipif(not PUBLISHED.is_dir(), reason=f"published clips not found at {PUBLISHED}")


def pose(pivot, elbow, wrist, grasp, handle, mid, head) -> np.ndarray:
    return np.array([pivot, elbow, wrist, grasp, handle, mid, head], dtype=np.float64)


def random_pose(rng: np.random.Generator, batch: tuple[int, ...] = ()) -> np.ndarray:
    return rng.normal(size=batch + (len(FEATURE_ROLES), 3))


def rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_straight_arm_and_straight_tool_give_zero_angles():
    # Everything along +x: upper arm, forearm and tool all point the same way.
    kp = pose([0, 0, 0], [1, 0, 0], [2, 0, 0], [2.1, 0, 0], [2.2, 0, 0], [2.5, 0, 0], [2.5, 0, -0.1])
    f = amp_features(kp)
    assert f.shape == (FEATURE_DIM,) and f.dtype == np.float32
    np.testing.assert_allclose(f[0:3], [1, 0, 0], atol=1e-7)
    np.testing.assert_allclose(f[3:6], [1, 0, 0], atol=1e-7)
    np.testing.assert_allclose(f[6:9], [1, 0, 0], atol=1e-7)
    assert f[9] == pytest.approx(0.0, abs=1e-6)
    assert f[10] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(f[11:14], [0, 0, -1], atol=1e-7)
    np.testing.assert_allclose(f[14:17], [2.5, 0, -0.1], atol=1e-7)  # no target: the origin


def test_head_offset_is_in_metres_in_the_strike_plane():
    # Target on +y of the pivot: the strike plane is the world turned by 90 degrees.
    kp = pose([0, 0, 0], [0, 0.3, 0], [0, 0.6, 0], [0, 0.65, 0], [0, 0.7, 0], [0, 0.9, 0], [0, 0.9, 0.45])
    f = amp_features(kp, target=[0.0, 0.8, 0.1])
    np.testing.assert_allclose(f[14:17], [0.1, 0.0, 0.35], atol=1e-6)


def test_right_angles_and_folded_arm():
    # Upper arm up (+z), forearm forward (+x): elbow at pi/2; tool pointing back along -x vs forearm: pi.
    kp = pose([0, 0, 0], [0, 0, 0.3], [0.2, 0, 0.3], [0.25, 0, 0.3], [0.3, 0, 0.3], [0.1, 0, 0.3], [0.1, 0, 0.2])
    f = amp_features(kp)
    np.testing.assert_allclose(f[0:3], [0, 0, 1], atol=1e-7)
    np.testing.assert_allclose(f[3:6], [1, 0, 0], atol=1e-7)
    np.testing.assert_allclose(f[6:9], [-1, 0, 0], atol=1e-7)
    assert f[9] == pytest.approx(math.pi / 2, abs=1e-6)
    assert f[10] == pytest.approx(math.pi, abs=1e-6)
    # Forearm folded straight back onto the upper arm: pi.
    kp[2] = [0, 0, 0.1]
    assert amp_features(kp)[9] == pytest.approx(math.pi, abs=1e-6)


def test_batch_shapes_match_frame_by_frame():
    rng = np.random.default_rng(0)
    kp = random_pose(rng, (4, 5))
    f = amp_features(kp)
    assert f.shape == (4, 5, FEATURE_DIM)
    np.testing.assert_array_equal(f[2, 3], amp_features(kp[2, 3]))
    target = rng.normal(size=(4, 5, 3))
    ft = amp_features(kp, target)
    np.testing.assert_allclose(ft[1, 4], amp_features(kp[1, 4], target[1, 4]), atol=1e-7)
    # One target shared by a whole batch broadcasts.
    np.testing.assert_allclose(amp_features(kp, target[0, 0]), amp_features(kp, np.broadcast_to(target[0, 0], (4, 5, 3))))


@pytest.mark.parametrize("yaw", [0.3, -1.2, math.pi / 2, math.pi, 2.9])
def test_rotating_keypoints_and_target_about_z_changes_nothing(yaw):
    rng = np.random.default_rng(1)
    kp = random_pose(rng, (16,))
    target = rng.normal(size=(16, 3)) * 2
    rot = rot_z(yaw)
    f = amp_features(kp, target)
    f_rot = amp_features(kp @ rot.T, target @ rot.T)
    np.testing.assert_allclose(f_rot, f, atol=1e-6)
    # Same as rotating the keypoints into the strike plane by hand.
    rots = strike_plane_rotation(kp[:, 0], target)
    in_plane = np.einsum("nij,nkj->nki", rots, kp - target[:, None, :])  # strike plane, target at 0
    np.testing.assert_allclose(amp_features(in_plane), f, atol=1e-6)
    # Without a target the features do see the rotation (the test can fail).
    assert np.abs(amp_features(kp @ rot.T) - amp_features(kp)).max() > 1e-2


def test_translation_changes_nothing():
    rng = np.random.default_rng(2)
    kp = random_pose(rng, (8,))
    target = rng.normal(size=(8, 3))
    shift = np.array([0.7, -1.3, 0.4])
    np.testing.assert_allclose(amp_features(kp + shift, target + shift), amp_features(kp, target), atol=1e-6)
    # Without a target only the directions and angles are free of where the arm stands.
    np.testing.assert_allclose(amp_features(kp + shift)[:, :14], amp_features(kp)[:, :14], atol=1e-6)
    np.testing.assert_allclose(amp_features(kp + shift)[:, 14:] - amp_features(kp)[:, 14:], np.tile(shift, (8, 1)), atol=1e-6)


def test_an_up_axis_is_the_table_frame_bit_for_bit():
    rng = np.random.default_rng(3)
    kp, target = random_pose(rng, (40,)), rng.normal(size=(40, 3))
    up = np.array([0.0, 0.0, 1.0])
    assert np.array_equal(amp_features(kp, target, up), amp_features(kp, target))
    assert np.array_equal(strike_plane_rotation(kp[:, 0], target, up), strike_plane_rotation(kp[:, 0], target))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_table_swing_turned_onto_a_wall_has_the_same_features(seed):
    """The strike frame is the nail's: a swing at a table nail turned so that the nail points
    along -x (a wall in front) and translated is, to the discriminator, the same swing."""
    rng = np.random.default_rng(seed)
    kp = random_pose(rng, (25,))
    target = np.array([0.6, 0.1, -0.1])
    table = amp_features(kp, target)
    to_table = strike_plane_rotation(kp[:, 0], target)  # (25, 3, 3) world -> strike frame
    wall_axis = np.array([-1.0, 0.0, 0.0])
    wall_target = np.array([0.8, -0.05, 0.3])
    to_wall = strike_plane_rotation(np.zeros(3), wall_target, wall_axis)  # the same for every pivot
    turned = np.einsum("ji,njk,nlk->nli", to_wall, to_table, kp - target) + wall_target
    np.testing.assert_allclose(amp_features(turned, wall_target, wall_axis), table, atol=1e-5)
    np.testing.assert_allclose(to_wall @ wall_axis, [0.0, 0.0, 1.0], atol=1e-12)  # the axis is the frame's z
    np.testing.assert_allclose(to_wall @ [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], atol=1e-12)  # forward is down the wall
    assert np.linalg.det(to_wall) == pytest.approx(1.0)


def test_target_puts_strike_plane_on_plus_x():
    # A planar arm striking toward +y, seen from a target on +y, equals the same arm striking toward +x.
    kp_x = pose([0, 0, 0.4], [0, 0, 0.6], [0.15, 0, 0.45], [0.18, 0, 0.4], [0.2, 0, 0.38], [0.27, 0, 0.36], [0.26, 0, 0.33])
    kp_y = kp_x @ rot_z(math.pi / 2).T
    np.testing.assert_allclose(amp_features(kp_y, [0.0, 0.5, 0.0]), amp_features(kp_x, [0.5, 0.0, 0.0]), atol=1e-6)
    rot = strike_plane_rotation(np.zeros(3), np.array([0.0, 2.0, 5.0]))
    np.testing.assert_allclose(rot @ np.array([0.0, 2.0, 0.0]), [2.0, 0.0, 0.0], atol=1e-12)


def test_degenerate_segments_and_target_stay_finite():
    kp = np.zeros((len(FEATURE_ROLES), 3))  # every segment has zero length
    f = amp_features(kp, target=np.zeros(3))  # target on the pivot: no yaw defined
    assert np.isfinite(f).all()
    np.testing.assert_array_equal(f, 0.0)
    np.testing.assert_allclose(strike_plane_rotation(np.zeros(3), np.array([0.0, 0.0, 1.0])), np.eye(3))


def test_rejects_wrong_shape():
    with pytest.raises(ValueError):
        amp_features(np.zeros((8, 3)))


def features_as_authors_angles(f: np.ndarray) -> np.ndarray:
    """The authors' 9 ang_* columns (angle / pi) recovered from the AMP features."""
    ac = lambda c: np.arccos(np.clip(c.astype(np.float64), -1, 1))  # noqa: E731
    cols = [ac(f[:, 0]), ac(f[:, 1]), ac(f[:, 2]), ac(f[:, 3]), ac(f[:, 5]), ac(f[:, 6]), ac(f[:, 8]), f[:, 10], f[:, 9]]
    return np.stack(cols, axis=1) / math.pi


@needs_published
@pytest.mark.parametrize("path", sorted(PUBLISHED.glob("*.json")) if PUBLISHED.is_dir() else [], ids=lambda p: p.stem)
def test_published_clip_features_agree_with_their_angle_columns(path):
    import json

    doc = json.loads(path.read_text())
    table = np.asarray(doc["Frames"], dtype=np.float64)
    published = table[:, [doc["DataF"].index(c) for c in ANGLE_COLUMNS]]
    clip = load_clip(path)
    f = amp_features(clip.feature_keypoints())
    assert f.shape == (clip.num_frames, FEATURE_DIM) and np.isfinite(f).all()
    np.testing.assert_allclose(features_as_authors_angles(f), published, atol=1e-3)
    np.testing.assert_allclose(authors_angles(clip.keypoints), published, atol=1e-9)
    # The clips already strike toward +x: the head at the strike as target changes no direction.
    target = clip.keypoints[clip.strike_frame(), -1]
    np.testing.assert_allclose(amp_features(clip.feature_keypoints(), target)[:, :14], f[:, :14], atol=1e-6)
