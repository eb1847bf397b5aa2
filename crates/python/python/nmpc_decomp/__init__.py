"""nmpc_decomp: decomposed NMPC for 6-axis robot arms (Reinhold, Baumann, Meurer 2023).

The Rust library nmpc-decomp with NumPy arrays in and out:

* ``Controller``: the receding-horizon controller, called once per robot cycle
  (``reset``, ``set_goal``, ``set_obstacles``, ``set_height_band``, ``step``);
* ``StepInfo``: what one step did (the fields and flags of the C ABI's ``NmpcStepInfo``);
* ``Robot``: forward kinematics, the 8 labelled inverse-kinematics branches, the wrist point
  and the Jacobians;
* ``simulate``: one scenario through the closed-loop simulator, as a ``Result`` with the time
  series, the metrics and the verdict.

Units are metres, radians and seconds; poses are 4x4 homogeneous matrices of the tool frame in
the world frame {w}. Bad input raises ``ValueError``, solver failures that are not statuses
raise ``RuntimeError``, each with the library's message. See docs/python.md.
"""

from ._native import (
    FLAG_COLD_START,
    FLAG_DEADLINE_HIT,
    FLAG_DEVIATION,
    FLAG_FALLBACK,
    FLAG_INFEASIBLE,
    FLAG_LIMITED,
    FLAG_SOFT_CONSTRAINT,
    FLAG_SOLVER_FAILED,
    FLAG_STOPPING,
    IK_MAX_SOLUTIONS,
    Controller,
    IkSolution,
    Result,
    Robot,
    StepInfo,
    __version__,
    simulate,
)

__all__ = [
    "Controller",
    "StepInfo",
    "Robot",
    "IkSolution",
    "Result",
    "simulate",
    "FLAG_FALLBACK",
    "FLAG_DEADLINE_HIT",
    "FLAG_INFEASIBLE",
    "FLAG_SOFT_CONSTRAINT",
    "FLAG_STOPPING",
    "FLAG_LIMITED",
    "FLAG_COLD_START",
    "FLAG_SOLVER_FAILED",
    "FLAG_DEVIATION",
    "IK_MAX_SOLUTIONS",
    "__version__",
]
