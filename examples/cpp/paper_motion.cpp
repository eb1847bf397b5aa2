// The paper's motion (Section 4.2) through the RAII wrapper nmpc_decomp.hpp; see
// examples/c/paper_motion.c for the set-up.   paper_motion_cpp [CONFIG.toml] Exits 0 when the final tool position is within 1 mm
// of the goal (a DEGRADED cycle is reported, not fatal: the wall-clock deadline may be hit on a
// loaded machine).
#include <cmath>
#include <cstdio>
#include <exception>

#include "nmpc_decomp.hpp"

static nmpc::Pose tool_down(double x, double y, double z) {
  return {-1, 0, 0, x, 0, 1, 0, y, 0, 0, -1, z, 0, 0, 0, 1};
}

int main(int argc, char **argv) {
  try {
    // The paper's defaults, or a configuration file (argv[1]).
    nmpc::Controller controller = argc > 1 ? nmpc::Controller::from_file(argv[1]) : nmpc::Controller();
    const nmpc::Pose start = tool_down(0.110, -0.350, -0.405);
    const nmpc::Pose goal = tool_down(0.780, 0.390, -0.405);
    nmpc::Joints q = controller.ik(start).at(0);  // front / elbow up / no flip
    controller.reset(0.0, q);
    controller.set_goal(goal, 0.5, 1.5);

    const double h = controller.cycle();
    const int cycles = static_cast<int>(std::lround(3.5 / h));
    int not_ok = 0;
    for (int i = 0; i < cycles; ++i) {
      NmpcStepInfo info;
      const NmpcStatus s = controller.step(i * h, q, q, &info);
      if (s != NMPC_OK) {
        std::fprintf(stderr, "cycle %d: %s (%s)\n", i, nmpc_status_str(s), controller.last_error());
        ++not_ok;
        if (s != NMPC_DEGRADED) return 1;
      }
    }
    const nmpc::Pose end = controller.fk(q);
    const double error = std::hypot(end[3] - goal[3], end[7] - goal[7], end[11] - goal[11]);
    std::printf("C++: %d cycles; final error %.4f mm\n", cycles, error * 1e3);
    if (error >= 1e-3) {
      std::fprintf(stderr, "FAILED: final error %.4f mm, %d cycles not OK\n", error * 1e3, not_ok);
      return 1;
    }
    // Errors surface as exceptions outside the cycle.
    try {
      controller.set_goal(tool_down(3.0, 0.0, 0.0), 4.0);
      std::fprintf(stderr, "FAILED: an unreachable goal was accepted\n");
      return 1;
    } catch (const nmpc::Error &e) {
      if (e.status() != NMPC_ERR_UNREACHABLE) return 1;
      std::printf("unreachable goal refused: %s\n", e.what());
    }
    return 0;
  } catch (const std::exception &e) {
    std::fprintf(stderr, "FAILED: %s\n", e.what());
    return 1;
  }
}
