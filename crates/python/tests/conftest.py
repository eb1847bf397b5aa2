"""Shared paths and helpers of the nmpc_decomp tests (pytest, run by ci/test.sh)."""

import pathlib

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
TOOL_DOWN = np.diag([-1.0, 1.0, -1.0])


def pose(position, rotation=TOOL_DOWN):
    """A 4x4 homogeneous pose."""
    h = np.eye(4)
    h[:3, :3] = rotation
    h[:3, 3] = position
    return h


#: The paper's motion (Section 4.2): tool down, from START to GOAL, t0 = 0.5 s, t1 = 2 s.
START = pose([0.110, -0.350, -0.405])
GOAL = pose([0.780, 0.390, -0.405])


@pytest.fixture(scope="session")
def root():
    return ROOT
