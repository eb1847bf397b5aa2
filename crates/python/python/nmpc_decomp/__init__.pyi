"""Type stubs of nmpc_decomp (the extension module nmpc_decomp._native)."""

import os
from typing import Any, Literal, Mapping, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

FLAG_FALLBACK: int
FLAG_DEADLINE_HIT: int
FLAG_INFEASIBLE: int
FLAG_SOFT_CONSTRAINT: int
FLAG_STOPPING: int
FLAG_LIMITED: int
FLAG_COLD_START: int
FLAG_SOLVER_FAILED: int
FLAG_DEVIATION: int
IK_MAX_SOLUTIONS: int

#: None (defaults), TOML text, a path (a str ending in ".toml", or an os.PathLike), or a dict
#: of the TOML keys.
Source = Union[None, str, "os.PathLike[str]", Mapping[str, Any]]
FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike
#: (center, velocity, radius), (center, radius), or {"center", "velocity"?, "radius"}.
Sphere = Union[
    Tuple[ArrayLike, ArrayLike, float],
    Tuple[ArrayLike, float],
    Mapping[str, Any],
]

class StepInfo:
    """What one step did: the fields of the C ABI's NmpcStepInfo, and its flags as booleans."""

    @property
    def solved(self) -> bool:
        """An OCP solve finished and was adopted for this cycle."""
    @property
    def solve_seconds(self) -> float:
        """Wall time of the last finished OCP solve, s (0 before the first)."""
    @property
    def iterations(self) -> int:
        """Solver iterations of that solve."""
    @property
    def solver_status(self) -> int:
        """IPOPT's return status (ApplicationReturnStatus) of that solve."""
    @property
    def min_clearance(self) -> float:
        """Commanded wrist point to the nearest widened sphere, m; negative inside; inf without obstacles."""
    @property
    def position_error(self) -> float:
        """Tool position of the command vs. the reference at the command's time, m."""
    @property
    def orientation_error(self) -> float:
        """Norm of the quaternion error vector of eq. (11), command vs. reference."""
    @property
    def flags(self) -> int:
        """Bit set of the FLAG_* constants."""
    @property
    def solver_faulted(self) -> bool:
        """Background mode: the solver thread caught a panic; the arm is being stopped."""
    @property
    def degraded(self) -> bool:
        """FLAG_FALLBACK or FLAG_STOPPING: the C ABI's NMPC_DEGRADED."""
    @property
    def fallback(self) -> bool: ...
    @property
    def deadline_hit(self) -> bool: ...
    @property
    def infeasible(self) -> bool: ...
    @property
    def soft_constraint(self) -> bool: ...
    @property
    def stopping(self) -> bool: ...
    @property
    def limited(self) -> bool: ...
    @property
    def cold_start(self) -> bool: ...
    @property
    def solver_failed(self) -> bool: ...
    @property
    def deviation(self) -> bool: ...
    def flag_names(self) -> list[str]:
        """The names of the raised flags, in bit order."""
    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict."""

class IkSolution:
    """One inverse-kinematics solution."""

    @property
    def q(self) -> FloatArray:
        """Joint angles, rad, each in (-pi, pi] (6)."""
    @property
    def branch(self) -> str:
        """"shoulder/elbow/wrist", e.g. "front/up/no-flip"."""
    @property
    def shoulder(self) -> Literal["front", "back"]: ...
    @property
    def elbow(self) -> Literal["up", "down"]: ...
    @property
    def wrist(self) -> Literal["no-flip", "flip"]: ...
    @property
    def wrist_singular(self) -> bool:
        """|sin q5| is tiny: q4 was set to its offset and q6 absorbs the rest."""
    @property
    def within_limits(self) -> bool:
        """Inside the joint position bounds."""

class Robot:
    """A 6R arm with a spherical wrist: DH rows or OPW parameters, base, tool and limits."""

    def __init__(self, robot: Source = None) -> None:
        """None: the Staubli TX2-90 of the paper's Table 2; else a robot file, its TOML text or a dict.

        Raises ValueError with the library's message for a robot that does not build.
        """
    @property
    def name(self) -> str: ...
    @property
    def limits(self) -> dict[str, FloatArray]:
        """position_min, position_max (rad), velocity (rad/s), acceleration (rad/s^2), jerk (rad/s^3)."""
    @property
    def wrist_reach(self) -> float:
        """d_f + sqrt(a_e^2 + d_e^2), m: the widening of the spheres in eq. (10f)."""
    def fk(self, q: ArrayLike) -> FloatArray:
        """The 4x4 tool pose in {w} at the 6 joints q (rad)."""
    def ik(self, pose: ArrayLike) -> list[IkSolution]:
        """Every real solution (up to 8, labelled) for a 4x4 tool pose; ValueError if unreachable."""
    def branch(self, q: ArrayLike) -> str:
        """The branch label of q, "shoulder/elbow/wrist"."""
    def wrist_point(self, q_m: ArrayLike) -> FloatArray:
        """The wrist point p_w^zeta(q_m) of eq. (2), m, from the arm joints q1..q3."""
    def jacobian(self, q: ArrayLike) -> FloatArray:
        """The geometric Jacobian J_w^e(q), 6x6 (rows: tool-point velocity, angular velocity)."""
    def arm_jacobian(self, q_m: ArrayLike) -> FloatArray:
        """J_trans(q_m) = d p_w^zeta / d q_m, 3x3."""
    def wrist_jacobian(self, q_o: ArrayLike) -> FloatArray:
        """J_rot(q_o), 3x3: the flange's angular velocity relative to {m}, in {m}, per wrist rate."""

class Controller:
    """The decomposed NMPC (or the full 6-DOF baseline), called once per robot cycle."""

    def __init__(self, config: Source = None) -> None:
        """A controller from a configuration (None: the paper's set-up; TOML text, a path or a dict).

        Raises ValueError (configuration) or RuntimeError (IPOPT refused it).
        """
    @property
    def cycle(self) -> float:
        """The robot cycle, s."""
    @property
    def mode(self) -> Literal["synchronous", "background"]: ...
    @property
    def robot(self) -> Robot:
        """The controller's robot (a copy)."""
    def reset(self, t: float, q: ArrayLike) -> bool:
        """At rest at q (6, rad) at time t. False in background mode when no plan came yet."""
    def set_goal(self, pose: ArrayLike, t_start: float, duration: Optional[float] = None) -> None:
        """Plans a motion to the 4x4 tool pose from t_start, lasting duration s (None: the shortest).

        Raises ValueError when the pose is unreachable or the duration too short.
        """
    def set_obstacles(self, t: float, obstacles: Sequence[Sphere]) -> None:
        """Replaces the obstacles (centres at time t, m; velocities m/s; radii m)."""
    def set_height_band(self, z_min: float = ..., z_max: float = ...) -> None:
        """The wrist height band z_min <= p_z <= z_max (m, {w}); -inf/inf: no bound."""
    def step(self, t: float, q: ArrayLike) -> Tuple[FloatArray, StepInfo]:
        """One robot cycle: the command for t + cycle (6, rad) and the step's StepInfo.

        A non-finite q raises ValueError, but the cycle advances: command() gives its command.
        """
    def command(self) -> FloatArray:
        """The last command (rad)."""
    def lead(self) -> float:
        """Background mode: how far the plans reach beyond the last command, s (0 synchronous)."""
    def fk(self, q: ArrayLike) -> FloatArray:
        """Robot.fk of the controller's robot."""
    def ik(self, pose: ArrayLike) -> list[IkSolution]:
        """Robot.ik of the controller's robot."""

class Violations(TypedDict):
    count: int
    worst: float

class Clearance(TypedDict):
    value: float
    t: float
    obstacle: str

class LimitUse(TypedDict):
    velocity: float
    acceleration: float
    jerk: float

class SolveStats(TypedDict):
    count: int
    failed: int
    mean: float
    std_dev: float
    median: float
    p99: float
    max: float
    deadline: float
    misses: int
    iterations_mean: float
    iterations_max: int

class RealTime(TypedDict):
    timing: Literal["real time", "deterministic"]
    mode: Literal["synchronous", "background"]
    fallback_cycles: int
    stops: int
    stop_cycles: int
    worst_reaction: float

class Metrics(TypedDict):
    position_error_max: float
    position_error_rms: float
    position_error_final: float
    orientation_error_max: float
    orientation_error_final: float
    wrist_clearance: Optional[Clearance]
    tool_clearance: Optional[Clearance]
    joint_positions: Violations
    joint_rates: Violations
    limit_use: LimitUse
    band: Violations
    spheres: Violations
    collisions: Violations
    wrist_z_max: float
    arrival_time: Optional[float]
    solves: SolveStats
    stopping_cycles: int
    real_time: RealTime

class Result:
    """A finished simulation: the time series (one row per robot cycle), the metrics, the verdict."""

    name: str
    title: str
    source: str
    timing: Literal["real time", "deterministic"]
    mode: Literal["synchronous", "background"]
    passed: bool
    verdict: Literal["pass", "FAIL"]
    failures: list[str]
    metrics: Metrics
    q0: FloatArray
    motion_end: float
    wall_seconds: float
    t: FloatArray
    q_cmd: FloatArray
    q: FloatArray
    q_ref: FloatArray
    tool: FloatArray
    tool_ref: FloatArray
    wrist: FloatArray
    wrist_ref: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    goal_position_error: FloatArray
    wrist_clearance: FloatArray
    tool_clearance: FloatArray
    solved: npt.NDArray[np.bool_]
    solve_seconds: FloatArray
    iterations: npt.NDArray[np.uint32]
    flags: npt.NDArray[np.uint32]
    data_time: FloatArray

def simulate(
    scenario: Union[str, "os.PathLike[str]", Mapping[str, Any]],
    *,
    deterministic: bool = False,
    mode: Optional[Literal["synchronous", "background"]] = None,
) -> Result:
    """Runs one scenario in the closed-loop simulator, as nmpc-eval does (the GIL released).

    deterministic=True: deadline off, solves take no time (nmpc-eval --deterministic).
    Raises OSError (unreadable file), ValueError (bad scenario, unreachable goal) or RuntimeError.
    """
