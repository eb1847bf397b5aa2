/*
 * The paper's motion (Reinhold et al. 2023, Section 4.2) through the C API: the tool moves from
 * p = (0.110, -0.350, -0.405) m to (0.780, 0.390, -0.405) m, pointing down (R = diag(-1, 1, -1)),
 * from t0 = 0.5 s to t1 = 2 s, on a 4 ms cycle, with an ideal robot (measured = commanded).
 *
 *   paper_motion [synchronous|background] [CONFIG.toml [SECONDS]]
 *
 * Without CONFIG.toml the paper's defaults are used (config/paper.toml), in the given mode. The
 * run lasts SECONDS of controller time (default 3.5).
 *
 * Background mode is paced in real time (one step every 4 ms), as a PLC would call it. Where the
 * solver misses its deadlines (a slow or loaded machine), the arm stops and the goal is planned
 * again from rest, so it arrives later: a background run goes on past SECONDS until the tool is
 * within 1 mm of the goal, for at most 20 s more, and prints when it got there.
 * Exits 0 when the final tool position is within 1 mm of the goal and no call failed (DEGRADED
 * cycles are counted, not fatal: the default wall-clock deadline may be hit on a loaded machine).
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "nmpc_decomp.h"

static void tool_down(double x, double y, double z, double pose[16]) {
  const double m[16] = {-1, 0, 0, x, 0, 1, 0, y, 0, 0, -1, z, 0, 0, 0, 1};
  memcpy(pose, m, sizeof m);
}

static int fail(NmpcController *ctl, const char *what, NmpcStatus s) {
  fprintf(stderr, "%s: %s (%s)\n", what, nmpc_status_str(s), nmpc_controller_last_error(ctl));
  nmpc_controller_free(ctl);
  return 1;
}

int main(int argc, char **argv) {
  const int background = argc > 1 && strcmp(argv[1], "background") == 0;
  NmpcController *ctl = NULL;
  char text[4096] = "", config[4096 + 64];
  if (argc > 2) {
    FILE *f = fopen(argv[2], "r");
    if (!f) {
      fprintf(stderr, "cannot open %s\n", argv[2]);
      return 1;
    }
    size_t len = fread(text, 1, sizeof text - 1, f);
    text[len] = 0;
    fclose(f);
  }
  /* Keys may not repeat in TOML: the mode is prepended only when the file has none. */
  const int has_mode = strncmp(text, "mode", 4) == 0 || strstr(text, "\nmode") != NULL;
  snprintf(config, sizeof config, "%s%s", has_mode ? "" : (background ? "mode = \"background\"\n" : ""), text);
  NmpcStatus s = nmpc_controller_new(config, &ctl);
  if (s != NMPC_OK) {
    char message[512];
    nmpc_config_check(config, message, sizeof message);
    fprintf(stderr, "nmpc_controller_new: %s (%s)\n", nmpc_status_str(s), message);
    return 1;
  }
  printf("libnmpc_decomp %s, %s mode\n", nmpc_version(), background ? "background" : "synchronous");

  /* Start: the first IK branch of the start pose (front / elbow up / no flip). */
  double start[16], goal[16], solutions[6 * NMPC_IK_MAX_SOLUTIONS];
  size_t n = 0;
  tool_down(0.110, -0.350, -0.405, start);
  tool_down(0.780, 0.390, -0.405, goal);
  if ((s = nmpc_ik(ctl, start, solutions, &n)) != NMPC_OK) return fail(ctl, "nmpc_ik", s);
  double q[6];
  memcpy(q, solutions, sizeof q);
  printf("start pose: %zu IK branches; starting at branch 0\n", n);

  double h = 0.0;
  nmpc_controller_cycle(ctl, &h);
  /* NMPC_NO_PLAN: the reset took effect; the first plan comes later, step() holds still. */
  s = nmpc_controller_reset(ctl, 0.0, q);
  if (s == NMPC_NO_PLAN) printf("reset: %s\n", nmpc_controller_last_error(ctl));
  else if (s != NMPC_OK) return fail(ctl, "reset", s);
  if ((s = nmpc_controller_set_goal(ctl, goal, 0.5, 1.5)) != NMPC_OK) return fail(ctl, "set_goal", s);

  const double seconds = argc > 3 ? atof(argv[3]) : 3.5;
  const int cycles = (int)lround((seconds > 0.0 ? seconds : 3.5) / h);
  const int most = cycles + (background ? (int)lround(20.0 / h) : 0);
  int degraded = 0, ran = 0;
  double worst_error = 0.0, slowest_solve = 0.0;
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  double pose[16];
  for (int i = 0; i < most; ++i) {
    NmpcStepInfo info;
    s = nmpc_controller_step(ctl, i * h, q, q, &info);
    if (s == NMPC_DEGRADED) {
      ++degraded;
    } else if (s != NMPC_OK) {
      return fail(ctl, "step", s);
    }
    if (info.solved && info.solve_seconds > slowest_solve) slowest_solve = info.solve_seconds;
    if (i * h >= 0.5 && i * h <= 2.0 && info.position_error > worst_error) worst_error = info.position_error;
    if (background) {
      next.tv_nsec += (long)(h * 1e9);
      if (next.tv_nsec >= 1000000000L) {
        next.tv_nsec -= 1000000000L;
        next.tv_sec += 1;
      }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    }
    ran = i + 1;
    if (ran >= cycles) {
      if ((s = nmpc_fk(ctl, q, pose)) != NMPC_OK) return fail(ctl, "nmpc_fk", s);
      const double dx = pose[3] - goal[3], dy = pose[7] - goal[7], dz = pose[11] - goal[11];
      if (sqrt(dx * dx + dy * dy + dz * dz) < 1e-3) break;
    }
  }

  if ((s = nmpc_fk(ctl, q, pose)) != NMPC_OK) return fail(ctl, "nmpc_fk", s);
  const double dx = pose[3] - goal[3], dy = pose[7] - goal[7], dz = pose[11] - goal[11];
  const double error = sqrt(dx * dx + dy * dy + dz * dz);
  printf("%d cycles (%.2f s), %d degraded; slowest adopted solve %.1f ms; tracking error during the motion <= %.3f mm; "
         "final error %.4f mm\n",
         ran, ran * h, degraded, slowest_solve * 1e3, worst_error * 1e3, error * 1e3);
  nmpc_controller_free(ctl);
  if (error >= 1e-3) {
    fprintf(stderr, "FAILED: final error %.4f mm (limit 1 mm), %d degraded cycles\n", error * 1e3, degraded);
    return 1;
  }
  return 0;
}
