"""The controller through Python: the paper's motion, the step report, the modes and the GIL."""

import threading
import time

import numpy as np
import pytest

import nmpc_decomp as nd
from conftest import GOAL, ROOT, START, pose

DETERMINISTIC = ROOT / "config" / "deterministic.toml"


def start_joints(ctl):
    # The first IK branch of the start pose (front/up/no-flip), as examples/c/paper_motion.c.
    return ctl.ik(START)[0].q


def run_paper_motion(ctl, end=3.5):
    """Runs the paper's motion in a closed loop with an ideal servo; returns the commands and
    the reports."""
    q = start_joints(ctl)
    assert ctl.reset(0.0, q)
    ctl.set_goal(GOAL, 0.5, 1.5)
    h = ctl.cycle
    commands, infos = [], []
    for i in range(int(round(end / h))):
        q, info = ctl.step(i * h, q)
        commands.append(q)
        infos.append(info)
    return np.array(commands), infos


def test_the_paper_motion_reaches_its_goal_within_the_limits():
    ctl = nd.Controller(DETERMINISTIC)
    assert ctl.mode == "synchronous" and ctl.cycle == pytest.approx(0.004)
    commands, infos = run_paper_motion(ctl)
    assert commands.shape == (875, 6) and commands.dtype == np.float64
    final = ctl.fk(commands[-1])
    error = np.linalg.norm(final[:3, 3] - GOAL[:3, 3])
    assert error < 1e-3, f"final error {error * 1e3:.3f} mm"
    # One solve per control horizon (40 ms = 10 cycles): 88 in 3.5 s, every one adopted.
    solved = [i for i in infos if i.solved]
    assert 80 <= len(solved) <= 90
    assert all(i.iterations > 0 and i.solver_status in (0, 1) for i in solved)
    assert not any(i.degraded for i in infos)
    # The command stream keeps the velocity limits in differences at the cycle.
    limits = ctl.robot.limits
    rates = np.abs(np.diff(commands, axis=0)) / ctl.cycle
    assert np.all(rates <= limits["velocity"] * (1 + 1e-9))
    assert np.all(commands >= limits["position_min"]) and np.all(commands <= limits["position_max"])
    # Without obstacles the clearance is infinite; the tracking error stays small.
    assert all(np.isinf(i.min_clearance) for i in infos)
    assert max(i.position_error for i in infos) < 5e-3


def test_the_step_report_has_the_fields_and_flags_of_NmpcStepInfo():
    ctl = nd.Controller(DETERMINISTIC)
    q = start_joints(ctl)
    ctl.reset(0.0, q)
    q_cmd, info = ctl.step(0.0, q)
    assert isinstance(info, nd.StepInfo)
    assert q_cmd.shape == (6,)
    d = info.to_dict()
    assert set(d) >= {
        "solved", "solve_seconds", "iterations", "solver_status",
        "min_clearance", "position_error", "orientation_error", "flags",
    }
    flags = {
        "fallback": nd.FLAG_FALLBACK, "deadline_hit": nd.FLAG_DEADLINE_HIT,
        "infeasible": nd.FLAG_INFEASIBLE, "soft_constraint": nd.FLAG_SOFT_CONSTRAINT,
        "stopping": nd.FLAG_STOPPING, "limited": nd.FLAG_LIMITED,
        "cold_start": nd.FLAG_COLD_START, "solver_failed": nd.FLAG_SOLVER_FAILED,
        "deviation": nd.FLAG_DEVIATION,
    }
    assert sorted(flags.values()) == [1 << k for k in range(9)]
    for name, bit in flags.items():
        assert getattr(info, name) == bool(info.flags & bit)
    assert info.flag_names() == [n for n, b in flags.items() if info.flags & b]
    # The first solve after a reset starts cold.
    assert info.solved and info.cold_start
    # A measurement 0.1 rad off raises DEVIATION (controller.deviation_tolerance = 0.05 rad).
    _, info = ctl.step(ctl.cycle, q_cmd + np.array([0.1, 0, 0, 0, 0, 0]))
    assert info.deviation and info.flags & nd.FLAG_DEVIATION


def test_a_dict_configuration_is_the_toml_one():
    import tomllib

    with open(DETERMINISTIC, "rb") as f:
        table = tomllib.load(f)
    table.pop("robot", None)  # its file path is relative to config/
    a = nd.Controller(table)
    b = nd.Controller(DETERMINISTIC.read_text().replace('file = "../crates', 'file = "crates'))
    for ctl in (a, b):
        q = start_joints(ctl)
        ctl.reset(0.0, q)
        ctl.set_goal(GOAL, 0.0, 1.5)
    for i in range(30):
        qa, _ = a.step(i * 0.004, a.command())
        qb, _ = b.step(i * 0.004, b.command())
        np.testing.assert_array_equal(qa, qb)


def test_obstacles_and_the_band_are_taken():
    ctl = nd.Controller(DETERMINISTIC)
    q = start_joints(ctl)
    ctl.reset(0.0, q)
    ctl.set_height_band(-0.6, 0.2)
    ctl.set_obstacles(0.0, [([0.5, 0.0, 0.3], [0.0, 0.0, 0.0], 0.05), ([0.5, 0.5, 0.5], 0.02),
                            {"center": np.array([0.0, 0.6, 0.4]), "radius": 0.1}])
    _, info = ctl.step(0.0, q)
    assert np.isfinite(info.min_clearance) and info.min_clearance > 0
    ctl.set_obstacles(0.0, [])
    _, info = ctl.step(ctl.cycle, q)


def test_the_background_mode_runs_behind_the_same_calls():
    ctl = nd.Controller(ROOT / "config" / "background.toml")
    assert ctl.mode == "background"
    q = start_joints(ctl)
    assert ctl.reset(0.0, q) is True
    assert ctl.lead() > 0
    start = time.monotonic()
    for i in range(50):  # paced at the cycle, as a cell calls it
        t = i * ctl.cycle
        time.sleep(max(0.0, start + t - time.monotonic()))
        q_cmd, info = ctl.step(t, q)
        assert q_cmd.shape == (6,)
    np.testing.assert_allclose(q_cmd, q, atol=1e-9)  # no goal: it holds still


def test_the_gil_is_released_while_a_solve_runs():
    # A Python thread counts while the controller solves; with the GIL held through the solves
    # it could not run at all during a call.
    ctl = nd.Controller(DETERMINISTIC)
    q = start_joints(ctl)
    ctl.reset(0.0, q)
    ctl.set_goal(GOAL, 0.0, 1.5)
    counts = []
    stop = threading.Event()

    def count():
        n = 0
        while not stop.is_set():
            n += 1
            if n % 1000 == 0:
                counts.append(n)

    inside = 0
    thread = threading.Thread(target=count)
    thread.start()
    try:
        time.sleep(0.05)
        for i in range(0, 200, 10):  # 20 steps that solve (every tenth cycle)
            before = len(counts)
            start = time.perf_counter()
            _, info = ctl.step(i * 0.004, ctl.command())
            elapsed = time.perf_counter() - start
            assert info.solved
            if elapsed > 0.002:
                inside += len(counts) - before
            for k in range(1, 10):
                ctl.step((i + k) * 0.004, ctl.command())
    finally:
        stop.set()
        thread.join()
    assert inside > 0, "the counting thread never ran during a solve"


def test_a_simulator_thread_runs_beside_the_controller():
    results = {}
    t = threading.Thread(target=lambda: results.setdefault(
        "r", nd.simulate(ROOT / "scenarios" / "4.2-tracking.toml", deterministic=True)))
    t.start()
    ctl = nd.Controller(DETERMINISTIC)
    commands, _ = run_paper_motion(ctl, end=0.8)
    t.join()
    assert results["r"].passed
    assert commands.shape == (200, 6)
