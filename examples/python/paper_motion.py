"""The paper's motion (Section 4.2) through nmpc_decomp.Controller, with a Matplotlib figure.

    python examples/python/paper_motion.py [--config CONFIG.toml] [--figure paper_motion.png]

The tool moves from (110, -350, -405) mm to (780, 390, -405) mm, pointing down, from t0 = 0.5 s
to t1 = 2 s, at the 4 ms robot cycle, until 3.5 s. The robot is ideal: it reaches each command
by the next cycle. The figure shows the tool path in the x-y plane, the tracking error and the
joint commands over time, and the solve times. Exits 1 if the final error is 1 mm or more.
"""

import argparse
import sys

import matplotlib.pyplot as plt
import numpy as np

import nmpc_decomp as nd

def tool_down(x, y, z):
    pose = np.diag([-1.0, 1.0, -1.0, 1.0])
    pose[:3, 3] = (x, y, z)
    return pose

def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None, help="a TOML configuration (default: the paper's)")
    parser.add_argument("--figure", default="paper_motion.png", help="where to write the figure")
    args = parser.parse_args()

    ctl = nd.Controller(args.config)
    start, goal = tool_down(0.110, -0.350, -0.405), tool_down(0.780, 0.390, -0.405)
    q = ctl.ik(start)[0].q  # front / elbow up / no flip
    ctl.reset(0.0, q)
    ctl.set_goal(goal, 0.5, 1.5)

    h = ctl.cycle
    t = np.arange(int(round(3.5 / h))) * h
    commands, errors, solves, degraded = [], [], [], 0
    for ti in t:
        q, info = ctl.step(ti, q)  # the ideal robot: the measurement is the last command
        commands.append(q)
        errors.append(info.position_error)
        if info.solved:
            solves.append((ti, info.solve_seconds, info.iterations))
        degraded += info.degraded
    commands = np.array(commands)
    tool = np.array([ctl.fk(qi)[:3, 3] for qi in commands])
    final = np.linalg.norm(tool[-1] - goal[:3, 3])
    solves = np.array(solves)

    fig, ax = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    ax[0, 0].plot(tool[:, 0], tool[:, 1], label="tool")
    ax[0, 0].plot(*start[:2, 3], "go", label="start")
    ax[0, 0].plot(*goal[:2, 3], "rx", label="goal")
    ax[0, 0].set(xlabel="x (m)", ylabel="y (m)", title="tool path, world frame {w}", aspect="equal")
    ax[0, 0].legend()
    ax[0, 1].plot(t + h, np.array(errors) * 1e3)
    ax[0, 1].set(xlabel="t (s)", ylabel="mm", title="tool position error, command vs. reference")
    for j in range(6):
        ax[1, 0].plot(t + h, commands[:, j], label=f"q{j + 1}")
    ax[1, 0].set(xlabel="t (s)", ylabel="rad", title="joint commands")
    ax[1, 0].legend(ncol=3)
    ax[1, 1].plot(solves[:, 0], solves[:, 1] * 1e3, ".")
    ax[1, 1].set(xlabel="t (s)", ylabel="ms", title=f"OCP solves ({len(solves)}), wall time")
    fig.suptitle(f"nmpc_decomp {nd.__version__}: the paper's motion (final error {final * 1e3:.4f} mm)")
    fig.savefig(args.figure, dpi=100)

    print(f"{len(t)} cycles, {len(solves)} solves (median {np.median(solves[:, 1]) * 1e3:.2f} ms, "
          f"{int(np.max(solves[:, 2]))} iterations at most), {degraded} degraded cycles; "
          f"final error {final * 1e3:.4f} mm; figure: {args.figure}")
    return 0 if final < 1e-3 else 1

if __name__ == "__main__":
    sys.exit(main())
