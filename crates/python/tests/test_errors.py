"""Bad input raises the documented exception with the library's message, and NaN never
crashes the interpreter."""

import math

import numpy as np
import pytest

import nmpc_decomp as nd
from conftest import GOAL, ROOT, START, pose

NAN = float("nan")


@pytest.fixture
def ctl():
    c = nd.Controller(ROOT / "config" / "deterministic.toml")
    c.reset(0.0, c.ik(START)[0].q)
    return c


def test_configuration_errors_name_the_key():
    with pytest.raises(ValueError, match="no_such_key"):
        nd.Controller("[controller]\nno_such_key = 1\n")
    with pytest.raises(ValueError, match="no_such_key"):
        nd.Controller({"ocp": {"no_such_key": 1}})
    with pytest.raises(ValueError):
        nd.Controller({"controller": {"cycle": -1.0}})
    with pytest.raises(ValueError, match="cannot read"):
        nd.Controller("does/not/exist.toml")
    with pytest.raises(ValueError):
        nd.Controller({"controller": {"cycle": NAN}})
    with pytest.raises(TypeError):
        nd.Controller(42)


def test_step_before_reset_is_a_runtime_error():
    c = nd.Controller()
    with pytest.raises(RuntimeError, match="reset"):
        c.step(0.0, np.zeros(6))
    with pytest.raises(RuntimeError, match="reset"):
        c.set_goal(GOAL, 0.5, 1.5)


def test_nan_and_wrong_shapes_raise_value_error(ctl):
    q = ctl.command()
    with pytest.raises(ValueError, match="6 numbers"):
        ctl.step(0.0, np.zeros(5))
    with pytest.raises(ValueError, match="6 numbers"):
        ctl.step(0.0, np.zeros((2, 6)))
    with pytest.raises(ValueError, match="not an array of numbers"):
        ctl.step(0.0, ["a"] * 6)
    with pytest.raises(ValueError, match="not finite"):
        ctl.step(NAN, q)
    with pytest.raises(ValueError, match="not finite"):
        ctl.reset(0.0, np.full(6, NAN))
    with pytest.raises(ValueError, match="not finite"):
        ctl.reset(math.inf, q)
    with pytest.raises(ValueError):
        ctl.reset(0.0, np.full(6, 10.0))  # outside the joint bounds


def test_a_nan_measurement_is_ignored_and_the_cycle_advances(ctl):
    ctl.set_goal(GOAL, 0.0, 1.5)
    q = ctl.command()
    for i in range(20):
        q, _ = ctl.step(i * 0.004, q)
    bad = q.copy()
    bad[2] = NAN
    with pytest.raises(ValueError, match="not finite"):
        ctl.step(20 * 0.004, bad)
    advanced = ctl.command()
    assert np.all(np.isfinite(advanced)) and not np.array_equal(advanced, q)
    q2, info = ctl.step(21 * 0.004, advanced)  # and on it goes
    assert np.all(np.isfinite(q2)) and not info.degraded


def test_time_going_back_is_refused_and_changes_nothing(ctl):
    q = ctl.command()
    ctl.step(0.1, q)
    before = ctl.command()
    with pytest.raises(ValueError, match="before the last step"):
        ctl.step(0.05, q)
    np.testing.assert_array_equal(ctl.command(), before)


def test_goal_errors(ctl):
    with pytest.raises(ValueError, match="unreachable|reach"):
        ctl.set_goal(pose([3.0, 0.0, 0.0]), 0.5, 1.5)
    skewed = GOAL.copy()
    skewed[0, 1] = 0.3
    with pytest.raises(ValueError, match="goal pose"):
        ctl.set_goal(skewed, 0.5, 1.5)
    with pytest.raises(ValueError, match="4x4"):
        ctl.set_goal(np.eye(3), 0.5, 1.5)
    with pytest.raises(ValueError, match="shortest"):
        ctl.set_goal(GOAL, 0.5, 0.01)  # too short: the message gives the shortest
    with pytest.raises(ValueError, match="not finite"):
        ctl.set_goal(GOAL, NAN, 1.5)
    bad = GOAL.copy()
    bad[0, 3] = NAN
    with pytest.raises(ValueError):
        ctl.set_goal(bad, 0.5, 1.5)


def test_obstacle_and_band_errors(ctl):
    with pytest.raises(ValueError, match="radius"):
        ctl.set_obstacles(0.0, [([0.5, 0.0, 0.3], [0, 0, 0], -0.1)])
    with pytest.raises(ValueError):
        ctl.set_obstacles(0.0, [([NAN, 0.0, 0.3], [0, 0, 0], 0.1)])
    with pytest.raises(ValueError):
        ctl.set_obstacles(0.0, [([0.5, 0.0, 0.3], [0, 0, 0], 0.1)] * 65)
    with pytest.raises(ValueError, match="center"):
        ctl.set_obstacles(0.0, [{"radius": 0.1}])
    with pytest.raises(ValueError):
        ctl.set_height_band(0.5, -0.5)
    with pytest.raises(ValueError):
        ctl.set_height_band(NAN, 0.5)
    # Nothing broke: the controller steps on.
    q, info = ctl.step(0.0, ctl.command())
    assert np.all(np.isfinite(q))


def test_kinematics_errors():
    r = nd.Robot()
    with pytest.raises(ValueError, match="not finite"):
        r.fk([NAN] * 6)
    with pytest.raises(ValueError, match="unreachable|reach"):
        r.ik(pose([5.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="3 numbers"):
        r.wrist_point([0.0, 0.0])
    with pytest.raises(ValueError):
        nd.Robot({"name": "broken", "joints": []})
    with pytest.raises(ValueError, match="not finite"):
        r.jacobian([0, 0, 0, 0, NAN, 0])


def test_scenario_errors(tmp_path):
    with pytest.raises(OSError):
        nd.simulate(tmp_path / "missing.toml")
    text = (ROOT / "scenarios" / "4.2-tracking.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("end_time = 3.5", "end_time = 3.5\nno_such_key = 1"))
    with pytest.raises(ValueError, match="no_such_key"):
        nd.simulate(bad)
    with pytest.raises(ValueError, match="mode"):
        nd.simulate(ROOT / "scenarios" / "4.2-tracking.toml", mode="sideways")
