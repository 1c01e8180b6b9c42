"""The rig from the parts, posing, the blends and the project fields (toonstudio.animation.rig)."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from toonstudio.animation import quat
from toonstudio.animation.rig import (REST, Pose, Rig, RigError, Skin, build_rig, check_pose, euler_matrix,
                                      part_transforms, pose_model, poses_from_dict)
from tests.animation.figure import figure


def samples(part, n=48):
    s = part.surface
    us = np.linspace(*s.domain_u, n, endpoint=False)
    return s.evaluate_grid(us, np.linspace(*s.domain_v, n)).reshape(-1, 3)


def test_joints_sit_at_the_junctions_and_the_biggest_part_is_the_root():
    rig = build_rig(figure())
    assert rig.root == "body"
    assert sorted(j.part for j in rig.joints) == ["arm_left", "arm_right", "head", "leg_left", "leg_right"]
    assert all(j.parent == "body" for j in rig.joints)
    arm = rig.joint("arm_right").pivot
    # the arm enters the body (x = 0.35 sqrt(1 - 0.5^2) = 0.30 at z = 1.25) about its axis
    assert 0.22 < arm[0] < 0.32 and abs(arm[1]) < 0.01 and abs(arm[2] - 1.25) < 0.03, arm
    head = rig.joint("head").pivot
    assert abs(head[0]) < 0.01 and 1.4 < head[2] < 1.52, head       # where the head meets the body top
    left, right = rig.joint("leg_left").pivot, rig.joint("leg_right").pivot
    assert np.allclose(left, np.array(right) * [-1, 1, 1], atol=0.01)  # the figure's mirror image


def test_posing_moves_a_part_rigidly_away_from_its_joint_and_leaves_the_rest():
    model = figure()
    rig = build_rig(model)
    joint = rig.joint("arm_right")
    posed = pose_model(model, rig, Pose({"arm_right": (0.0, -60.0, 0.0)}))
    before = {p.name: p.surface.control_points.reshape(-1, 3) for p in model.parts}
    after = {p.name: p.surface.control_points.reshape(-1, 3) for p in posed.parts}
    R, c = euler_matrix((0, -60, 0)), np.asarray(joint.pivot)
    far = np.linalg.norm(before["arm_right"] - c, axis=1) > joint.blend[1]
    assert far.sum() > 100
    assert np.allclose(after["arm_right"][far], (before["arm_right"][far] - c) @ R.T + c, atol=1e-9)
    tip = after["arm_right"][np.argmax(before["arm_right"][:, 0])]
    assert tip[2] > 1.25 + 0.5                                      # -60 about y raises the +x arm
    for name in ("head", "leg_left", "arm_left"):
        assert np.array_equal(after[name], before[name])
    body_far = np.linalg.norm(before["body"] - c, axis=1) > joint.blend[1]
    assert np.allclose(after["body"][body_far], before["body"][body_far])


def _junction_opening(model, posed, part, parent, tol=0.04):
    """How far the samples of `part` that touch `parent` at rest move away from the samples of
    `parent` they touched (the same surface parameters before and after): the crack a pose opens."""
    names = [p.name for p in model.parts]
    a0, b0 = samples(model.parts[names.index(part)]), samples(model.parts[names.index(parent)])
    dist, nearest = cKDTree(b0).query(a0)
    touch = dist < tol
    a1, b1 = samples(posed.parts[names.index(part)]), samples(posed.parts[names.index(parent)])
    return float(np.linalg.norm((a1 - b1[nearest]) - (a0 - b0[nearest]), axis=1)[touch].mean())


@pytest.mark.parametrize("blend", ["dq", "linear"])
@pytest.mark.parametrize("part, pose", [("arm_right", (0.0, -50.0, 0.0)), ("arm_left", (0.0, 30.0, 40.0))])
def test_the_blend_keeps_a_junction_closed_where_rigid_parts_crack(blend, part, pose):
    model = figure()
    rig = build_rig(model)
    rigid = Rig(rig.root, tuple(j.__class__(j.part, j.parent, j.pivot, j.limits_deg, (0.0, 1e-9)) for j in rig.joints))
    pose = Pose({part: pose})
    blended = _junction_opening(model, pose_model(model, rig, pose, blend), part, "body")
    cracked = _junction_opening(model, pose_model(model, rigid, pose, blend), part, "body")
    assert blended < 0.7 * cracked, (blended, cracked)


def test_dual_quaternions_keep_the_distance_to_the_pivot_where_linear_blending_shrinks_it():
    # Kavan et al. 2008, Fig. 2: half of the identity and half of a 90 degree turn
    T = np.tile(np.eye(4), (2, 1, 1))
    T[1, :3, :3] = euler_matrix((0, 0, 90))
    p = np.array([[1.0, 0.0, 0.0]])
    R, t = quat.blend_dual(*quat.dual_from_transform(T), np.array([[0.5, 0.5]]))
    dq = R[0] @ p[0] + t[0]
    assert np.isclose(np.linalg.norm(dq), 1.0) and np.allclose(dq, [np.sqrt(0.5), np.sqrt(0.5), 0])
    linear = 0.5 * p[0] + 0.5 * T[1, :3, :3] @ p[0]
    assert np.isclose(np.linalg.norm(linear), np.sqrt(0.5))


def test_forward_kinematics_compose_down_the_hierarchy():
    model = figure()
    rig = build_rig(model)
    pose = Pose({"arm_right": (10.0, 20.0, 30.0)}, (0.1, 0.0, -0.2))
    T = part_transforms(rig, pose)
    assert np.allclose(T["body"][:3, 3], [0.1, 0, -0.2]) and np.allclose(T["body"][:3, :3], np.eye(3))
    pivot = np.asarray(rig.joint("arm_right").pivot)
    assert np.allclose(T["arm_right"][:3, :3] @ pivot + T["arm_right"][:3, 3], pivot + [0.1, 0, -0.2])
    assert np.allclose(T["head"], T["body"])
    assert all(np.allclose(m, np.eye(4)) for m in part_transforms(rig, REST).values())
    skin = Skin(model, rig)
    for ps in skin.parts.values():
        assert np.allclose(ps.weights.sum(axis=1), 1.0) and ps.weights.min() >= 0


def test_the_rig_and_poses_round_trip_and_bad_fields_are_named():
    model = figure()
    rig = build_rig(model)
    again = Rig.from_dict(rig.to_dict())
    assert [j.part for j in again.joints] == [j.part for j in rig.joints]
    assert np.allclose(again.joint("head").pivot, rig.joint("head").pivot, atol=1e-6)
    again.check_model(model)
    poses = poses_from_dict({"wave": Pose({"arm_right": (0, -45, 0)}, residual=0.02).to_dict()})
    assert set(poses) == {"rest", "wave"} and poses["wave"].rotation("arm_right") == (0, -45, 0)
    check_pose(rig, poses["wave"])
    bad = rig.to_dict()
    bad["joints"][0]["parent"] = "tail"
    with pytest.raises(RigError, match=r"rig\.joints\[0\]\.parent"):
        Rig.from_dict(bad)
    bad = rig.to_dict()
    bad["joints"][1]["pivot"] = [0, "x", 1]
    with pytest.raises(RigError, match=r"rig\.joints\[1\]\.pivot"):
        Rig.from_dict(bad)
    with pytest.raises(RigError, match=r"poses\.wave\.translation"):
        poses_from_dict({"wave": {"rotations_deg": {}, "translation": [0, 0]}})
    with pytest.raises(RigError, match=r"pose\.rotations_deg\.tail"):
        check_pose(rig, Pose({"tail": (0, 0, 0)}))
    locked = Rig.from_dict({**rig.to_dict(), "joints": [{**j.to_dict(), "limits_deg": [[0, 0], [-90, 10], [0, 0]]}
                                                        for j in rig.joints]})
    with pytest.raises(RigError, match=r"outside the limits"):
        check_pose(locked, Pose({"head": (0, 45, 0)}))
