"""A closed loop with nmpc_decomp.Controller where the plant is a plain NumPy integrator, standing
in for the user's own simulator (MuJoCo, PyBullet, a digital twin).

    python examples/python/closed_loop.py [--config CONFIG.toml] [--noise STD_RAD] [--seed N]

The plant is six joint servos: each follows its position command as a first-order lag
(time constant 8 ms), integrated with explicit Euler at 1 ms inside the 4 ms robot cycle, and
measured with Gaussian noise. The scene is the paper's Section 4.3 (a): the motion 40 mm lower,
four fixed spheres and a lower bound on the wrist height, handed to the controller every cycle
as a perception loop would. Exits 1 if the tool does not end within 1 mm of the goal or the
wrist enters a widened sphere.
"""

import argparse
import sys

import numpy as np

import nmpc_decomp as nd

SPHERES = [  # centre (m), velocity (m/s), radius (m): scenarios/4.3a-fixed-obstacles-lower-bound.toml
    ([0.34, -0.64, -0.418], [0.0, 0.0, 0.0], 0.06),
    ([0.71, -0.40, -0.418], [0.0, 0.0, 0.0], 0.06),
    ([0.83, -0.09, -0.418], [0.0, 0.0, 0.0], 0.06),
    ([0.58, 0.16, -0.418], [0.0, 0.0, 0.0], 0.06),
]


class IntegratorPlant:
    """Joint servos as first-order lags, q' = (q_cmd - q) / tau, by explicit Euler."""

    def __init__(self, q0, tau=0.008, dt=0.001, noise=0.0, seed=0):
        self.q = np.array(q0, dtype=float)
        self.tau, self.dt, self.noise = tau, dt, noise
        self.rng = np.random.default_rng(seed)

    def measure(self):
        return self.q + self.rng.normal(0.0, self.noise, 6) if self.noise > 0 else self.q.copy()

    def advance(self, q_cmd, duration):
        for _ in range(int(round(duration / self.dt))):
            self.q += self.dt / self.tau * (q_cmd - self.q)


def tool_down(x, y, z):
    pose = np.diag([-1.0, 1.0, -1.0, 1.0])
    pose[:3, 3] = (x, y, z)
    return pose


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None, help="a TOML configuration (default: the paper's)")
    parser.add_argument("--noise", type=float, default=1e-4, help="measurement noise, rad (std)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    ctl = nd.Controller(args.config)
    robot = ctl.robot
    goal = tool_down(0.780, 0.390, -0.445)
    q0 = ctl.ik(tool_down(0.110, -0.350, -0.445))[0].q
    plant = IntegratorPlant(q0, noise=args.noise, seed=args.seed)
    ctl.reset(0.0, q0)
    ctl.set_height_band(z_min=-0.228)
    ctl.set_goal(goal, 0.5, 1.5)

    h = ctl.cycle
    reach = robot.wrist_reach
    clearance, flagged = np.inf, {}
    for i in range(int(round(3.5 / h))):
        t = i * h
        ctl.set_obstacles(t, SPHERES)
        q_cmd, info = ctl.step(t, plant.measure())
        plant.advance(q_cmd, h)
        for name in info.flag_names():
            flagged[name] = flagged.get(name, 0) + 1
        wrist = robot.wrist_point(plant.q[:3])
        clearance = min(clearance, min(np.linalg.norm(wrist - np.array(c)) - (r + reach) for c, _, r in SPHERES))

    final = np.linalg.norm(robot.fk(plant.q)[:3, 3] - goal[:3, 3])
    print(f"final error {final * 1e3:.4f} mm; smallest wrist clearance to a widened sphere "
          f"{clearance * 1e3:.1f} mm; flags raised (cycles): {flagged or 'none'}")
    return 0 if final < 1e-3 and clearance > -1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
