"""One scenario through nmpc_decomp.simulate, against the Rust simulator's own run of it
(crates/python/oracle: nmpc-sim-metrics, the code nmpc-eval runs)."""

import math
import os
import subprocess
import tomllib

import numpy as np
import pytest

import nmpc_decomp as nd
from conftest import ROOT

SCENARIO = ROOT / "scenarios" / "4.3a-fixed-obstacles-lower-bound.toml"
#: Metrics that are wall-clock times or depend on them: not compared.
TIMES = {"solves.mean", "solves.std_dev", "solves.median", "solves.p99", "solves.max", "solves.misses",
         "solves.deadline"}


def oracle_binary():
    exe = os.environ.get("NMPC_SIM_METRICS") or str(ROOT / "target" / "release" / "nmpc-sim-metrics")
    if not os.path.exists(exe):
        subprocess.run(["cargo", "build", "--release", "--locked", "-p", "nmpc-python-oracle"], cwd=ROOT, check=True)
    return exe


def rust_metrics(scenario):
    out = subprocess.run([oracle_binary(), str(scenario), "--deterministic"], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    values = {}
    for line in out.splitlines():
        key, _, value = line.partition(" ")
        values[key] = value
    return values


def flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


@pytest.fixture(scope="module")
def result():
    return nd.simulate(SCENARIO, deterministic=True)


def test_simulate_matches_the_rust_simulator_to_1e9(result):
    rust = rust_metrics(SCENARIO)
    ours = flatten(result.metrics)
    for name in ("wrist_clearance", "tool_clearance"):
        if ours.get(name, 0) is None:
            ours[name] = None
    assert rust.pop("cycles") == str(len(result.t))
    assert rust.pop("passed") == str(result.passed).lower()
    compared = 0
    for key, text in rust.items():
        assert key in ours, f"{key} missing from simulate()'s metrics"
        value = ours[key]
        if text == "None":
            assert value is None, key
        elif isinstance(value, str):
            assert value == text, key
        elif isinstance(value, (int, bool)) and not isinstance(value, float) and "." not in text and "e" not in text:
            assert value == int(text), key
        else:
            expected = float(text)
            assert (math.isinf(expected) and value == expected) or abs(value - expected) <= 1e-9, \
                f"{key}: python {value!r} vs rust {expected!r}"
        compared += 1
    assert compared >= 30
    assert not (set(rust) & TIMES)


def test_the_result_holds_the_time_series_and_the_verdict(result):
    n = len(result.t)
    assert n == 875 and result.t[0] == pytest.approx(0.004) and result.t[-1] == pytest.approx(3.5)
    for name in ("q_cmd", "q", "q_ref"):
        assert getattr(result, name).shape == (n, 6)
    for name in ("tool", "tool_ref", "wrist", "wrist_ref", "position_error", "orientation_error"):
        assert getattr(result, name).shape == (n, 3)
    for name in ("goal_position_error", "wrist_clearance", "tool_clearance", "solve_seconds", "data_time"):
        assert getattr(result, name).shape == (n,)
    assert result.solved.dtype == np.bool_ and result.flags.dtype == np.uint32
    assert result.timing == "deterministic" and result.mode == "synchronous"
    assert result.passed and result.verdict == "pass" and result.failures == []
    m = result.metrics
    assert m["wrist_clearance"]["value"] == pytest.approx(np.min(result.wrist_clearance), abs=1e-15)
    assert m["position_error_final"] == pytest.approx(result.goal_position_error[-1], abs=1e-15)
    assert m["solves"]["count"] == int(np.sum(result.solved))
    # The series agree with the kinematics: the tool is FK of the simulated joints.
    robot = nd.Robot()
    for i in (0, n // 2, n - 1):
        np.testing.assert_allclose(robot.fk(result.q[i])[:3, 3], result.tool[i], atol=1e-12)


def test_a_dict_scenario_is_the_file(result, monkeypatch):
    with open(SCENARIO, "rb") as f:
        table = tomllib.load(f)
    monkeypatch.chdir(SCENARIO.parent)  # relative paths in a dict resolve against the cwd
    again = nd.simulate(table, deterministic=True)
    np.testing.assert_array_equal(again.q_cmd, result.q_cmd)
    assert flatten(again.metrics)["position_error_rms"] == flatten(result.metrics)["position_error_rms"]
