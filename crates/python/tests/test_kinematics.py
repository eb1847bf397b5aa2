"""Kinematics through Python: the 2048 published OPW cases (FK and the IK branch sets), and the
identities FK(IK(T)) = T, the wrist point and the Jacobians against finite differences."""

import math
import pathlib

import numpy as np
import pytest
import yaml

import nmpc_decomp as nd
from conftest import GOAL, ROOT, START, pose

#: The shared data where it exists (../shared/data), else the repository's copy.
SHARED = ROOT.parent / "shared" / "data" / "opw_cases.yaml"
COPY = ROOT / "crates" / "kinematics" / "tests" / "data" / "opw_cases.yaml"

#: The two robots of the cases (rs-opw-kinematics' parameter sets), in the OPW base frame, to
#: the flange, with joint limits wide enough for every published branch.
OPW = {
    "Irb2400_10": dict(a1=0.100, a2=-0.135, b=0.0, c1=0.615, c2=0.705, c3=0.755, c4=0.085,
                       offsets_deg=[0.0, 0.0, -90.0, 0.0, 0.0, 0.0], sign_corrections=[1.0] * 6),
    "KukaKR6_R700_sixx": dict(a1=0.025, a2=-0.035, b=0.0, c1=0.400, c2=0.315, c3=0.365, c4=0.080,
                              offsets_deg=[0.0, -90.0, 0.0, 0.0, 0.0, 0.0],
                              sign_corrections=[-1.0, 1.0, 1.0, -1.0, 1.0, -1.0]),
}


def opw_robot(name):
    wide = {"position_min_deg": -360.0, "position_max_deg": 360.0, "velocity_deg_s": 57.3}
    return nd.Robot({"name": name, "opw": OPW[name], "joints": [dict(wide) for _ in range(6)]})


def rotation_from_quaternion(x, y, z, w):
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def angle_between(ra, rb):
    # atan2 of the rotation's sine and cosine: exact near 0, where acos of the cosine is not.
    r = ra.T @ rb
    s = np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2.0
    return math.atan2(s, (np.trace(r) - 1.0) / 2.0)


def circle_distance(a, b):
    d = np.abs(np.asarray(a) - np.asarray(b)) % (2 * math.pi)
    return np.minimum(d, 2 * math.pi - d)


@pytest.fixture(scope="module")
def cases():
    path = SHARED if SHARED.exists() else COPY
    with open(path) as f:
        data = yaml.safe_load(f)["cases"]
    if SHARED.exists():
        assert SHARED.read_bytes() == COPY.read_bytes(), "the repository's copy differs from the shared data"
    return data


def test_the_published_opw_cases_match_forward_and_inverse(cases):
    assert len(cases) == 2048
    robots = {name: opw_robot(name) for name in OPW}
    compared = singular = 0
    for case in cases:
        r = robots[case["parameters"]]
        q = np.radians(case["joints"])
        target = pose(case["pose"]["translation"], rotation_from_quaternion(*case["pose"]["quaternion"]))
        fk = r.fk(q)
        assert np.linalg.norm(fk[:3, 3] - target[:3, 3]) < 1e-9, case["id"]
        assert angle_between(fk[:3, :3], target[:3, :3]) < 1e-8, case["id"]

        ours = r.ik(target)
        published = [np.radians(s) for s in case["solutions"]]
        assert len({s.branch for s in ours}) == len(ours), "branch labels repeat"
        if any(s.wrist_singular for s in ours):
            # A one-parameter family: every solution must reproduce the pose, and each published
            # one has a twin with the same arm joints and q5.
            for s in ours:
                h = r.fk(s.q)
                assert np.linalg.norm(h[:3, 3] - target[:3, 3]) < 1e-9, case["id"]
            for p in published:
                assert any(np.all(circle_distance(s.q[[0, 1, 2, 4]], p[[0, 1, 2, 4]]) < 1e-6) for s in ours)
            singular += 1
            continue
        assert len(ours) == len(published), case["id"]
        for p in published:
            assert any(np.all(circle_distance(s.q, p) < 1e-7) for s in ours), case["id"]
        compared += 1
    assert compared > 2000, f"only {compared} branch sets compared ({singular} singular)"


def test_every_labelled_branch_reproduces_the_pose():
    r = nd.Robot()
    assert r.name.startswith("Staubli TX2-90")
    for target in (START, GOAL):
        solutions = r.ik(target)
        assert 1 <= len(solutions) <= nd.IK_MAX_SOLUTIONS
        labels = [s.branch for s in solutions]
        assert len(set(labels)) == len(labels)
        for s in solutions:
            assert s.branch == f"{s.shoulder}/{s.elbow}/{s.wrist}"
            assert r.branch(s.q) == s.branch
            assert np.all(s.q > -math.pi) and np.all(s.q <= math.pi)
            np.testing.assert_allclose(r.fk(s.q), target, atol=1e-9)
            lim = r.limits
            inside = bool(np.all(s.q >= lim["position_min"]) and np.all(s.q <= lim["position_max"]))
            assert s.within_limits == inside
    # The paper's start: the first branch is front/up/no-flip, and inside the bounds.
    first = r.ik(START)[0]
    assert first.branch == "front/up/no-flip" and first.within_limits


def test_robot_files_and_texts_give_the_same_robot():
    by_file = nd.Robot(ROOT / "crates" / "kinematics" / "robots" / "staubli_tx2_90_opw.toml")
    default = nd.Robot()
    q = np.array([0.3, -0.4, 0.5, 0.6, -0.7, 0.8])
    np.testing.assert_allclose(by_file.fk(q), default.fk(q), atol=1e-12)
    text = (ROOT / "crates" / "kinematics" / "robots" / "staubli_tx2_90.toml").read_text()
    np.testing.assert_allclose(nd.Robot(text).fk(q), default.fk(q), atol=1e-15)
    ctl = nd.Controller()
    np.testing.assert_array_equal(ctl.fk(q), default.fk(q))
    assert ctl.robot.name == default.name


def test_the_wrist_point_and_the_jacobians_are_the_derivatives():
    r = nd.Robot()
    rng = np.random.default_rng(7)
    eps = 1e-6
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 6)
        q_m, q_o = q[:3], q[3:]
        # The wrist point is the tool frame's origin moved back by the tool and the flange along
        # the flange's z axis (the TX2-90's tool is a pure z offset).
        h = r.fk(q)
        reach = r.wrist_reach
        np.testing.assert_allclose(r.wrist_point(q_m), h[:3, 3] - reach * h[:3, 2], atol=1e-12)
        # J_trans against central differences of the wrist point.
        j_trans = r.arm_jacobian(q_m)
        fd = np.column_stack([(r.wrist_point(q_m + eps * e) - r.wrist_point(q_m - eps * e)) / (2 * eps)
                              for e in np.eye(3)])
        np.testing.assert_allclose(j_trans, fd, atol=1e-8)
        # J_w^e: the linear rows against differences of the tool position, the angular rows
        # against the rotation's difference (R' R^T is skew, its axial vector the rate).
        j = r.jacobian(q)
        assert j.shape == (6, 6)
        for k, e in enumerate(np.eye(6)):
            hp, hm = r.fk(q + eps * e), r.fk(q - eps * e)
            np.testing.assert_allclose(j[:3, k], (hp[:3, 3] - hm[:3, 3]) / (2 * eps), atol=1e-8)
            w = (hp[:3, :3] - hm[:3, :3]) / (2 * eps) @ h[:3, :3].T
            np.testing.assert_allclose(j[3:, k], [w[2, 1], w[0, 2], w[1, 0]], atol=1e-8)
        # J_rot is the wrist block of J_w^e in {m}: R_w^m J_rot = the angular rows of columns 4..6.
        j_rot = r.wrist_jacobian(q_o)
        assert j_rot.shape == (3, 3)
        np.testing.assert_allclose(np.linalg.norm(j_rot, axis=0), np.linalg.norm(j[3:, 3:], axis=0), atol=1e-12)
