/*
 * Soak test of libnmpc_decomp (issue 17): one controller driven for N cycles through the C ABI,
 * as a cell would, with everything that goes wrong in a cell at random (seeded):
 *
 *  - goal changes: random poses from random joint configurations inside the bounds (planned
 *    with a duration of 1-3 s, or the shortest within the limits), one every 8 s;
 *  - obstacles that appear, move at constant velocity, disappear, and are re-sent every cycle
 *    (a camera-fed cell; an empty set is re-sent too); spawned at least 0.6 m from the tool and
 *    from the goal, in the first 5 s of half of the goal windows (chosen at random);
 *  - height band changes (none, or a wide band);
 *  - resets (at the command, while the arm is at rest, as a cell does after a stop);
 *  - bursts of bad input: NaN or inf in the measurement, a NaN time, NULL pointers;
 *  - time jitter: the step times are the cycle grid shifted by up to +-20 % of a cycle;
 *  - solver stalls of 0.1-0.5 s (background mode; the test hook of a library built with the
 *    cargo feature fault-injection).
 *
 * It counts the statuses by kind, the commands outside any limit (position bounds, and velocity,
 * acceleration and jerk in backward differences at the cycle, checked from the command stream
 * against the robot file's limits, independently of the library's envelope), the heap calls
 * inside step() (a malloc interposer, as in examples/c/rt_step.c), the goals reached against the
 * goals reachable, and the longest stop (consecutive STOPPING cycles).
 *
 * A goal is reachable when set_goal accepted it, no obstacle was present during its 8 s window
 * (an obstacle between the arm and the goal can hold the wrist in a local minimum of the tracking
 * cost: the NMPC is a local planner), and no reset came before the tool was within 1 mm of it (a
 * reset forgets the goal; one after the arrival leaves the arm there). It is reached when the tool
 * is within 1 mm of it at the end of its window. The other goals are counted apart, as
 * obstructed, with how many of them were reached.
 *
 *   soak synchronous|background N [SEED [-v]]     (-v: one line per goal)
 *
 * Background mode is paced in real time (4 ms of wall time per cycle); synchronous mode runs as
 * fast as the solves allow. Exits non-zero on a limit violation, a heap call inside step() in
 * background mode after warm-up, an unexpected status, or a reachable goal not reached (unless
 * SOAK_GOALS=report: then the goal criterion is printed, not judged).
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "nmpc_decomp.h"

/* The heap-call counter: the interposer. */
#include "../examples/c/heap_counter.h"

/* ---- the robot's limits, from crates/kinematics/robots/staubli_tx2_90.toml ------------------
 * Position bounds and velocities of the data sheet (degrees); acceleration 2.5 x velocity per
 * second and jerk 10 x acceleration per second, the file's documented defaults. */
static const double POS_MIN_DEG[6] = {-180.0, -130.0, -145.0, -270.0, -115.0, -270.0};
static const double POS_MAX_DEG[6] = {180.0, 147.5, 145.0, 270.0, 140.0, 270.0};
static const double VEL_DEG[6] = {265.0, 210.0, 315.0, 450.0, 370.0, 630.0};
#define RTOL 1e-9

static double rad(double deg) { return deg * M_PI / 180.0; }

/* ---- seeded randomness -------------------------------------------------------------------- */
static uint64_t rng_state;
static double uniform(double a, double b) {
  rng_state ^= rng_state << 13;
  rng_state ^= rng_state >> 7;
  rng_state ^= rng_state << 17;
  return a + (b - a) * (double)(rng_state >> 11) / 9007199254740992.0;
}
static int chance(double p) { return uniform(0.0, 1.0) < p; }

/* ---- the run ------------------------------------------------------------------------------ */
#define MAX_OBSTACLES 3
#define H 0.004
#define GOAL_WINDOW 8.0
#define WARM_UP 250

typedef struct {
  NmpcSphere s; /* centre at t_set */
  double t_set, t_end;
} Obstacle;

typedef struct {
  long statuses[16];
  long unexpected;
  long violations;
  long heap_calls, heap_steps;
  long goals_set, goals_refused, goals_reachable, goals_reached, goals_obstructed, obstructed_reached;
  long longest_stop, stop_run;
  long bad_input, resets, stalls, spawns, bands;
  double worst[3];
} Stats;

static void add_status(Stats *st, NmpcStatus s) {
  if ((unsigned)s < 16) ++st->statuses[s];
}

/* Checks the delivered command `q` after `hist` (the three before it). */
static void check(Stats *st, double hist[3][6], const double q[6], long cycle) {
  for (int j = 0; j < 6; ++j) {
    const double v = (q[j] - hist[2][j]) / H, v1 = (hist[2][j] - hist[1][j]) / H,
                 v2 = (hist[1][j] - hist[0][j]) / H;
    const double a = (v - v1) / H, a1 = (v1 - v2) / H, jerk = (a - a1) / H;
    const double vmax = rad(VEL_DEG[j]), amax = 2.5 * vmax, jmax = 10.0 * amax;
    const double r[3] = {fabs(v) / vmax, fabs(a) / amax, fabs(jerk) / jmax};
    int bad = !isfinite(q[j]) || q[j] < rad(POS_MIN_DEG[j]) - 1e-12 || q[j] > rad(POS_MAX_DEG[j]) + 1e-12;
    for (int k = 0; k < 3; ++k) {
      if (r[k] > st->worst[k]) st->worst[k] = r[k];
      if (r[k] > 1.0 + RTOL) bad = 1;
    }
    if (bad) {
      if (st->violations < 5)
        fprintf(stderr, "cycle %ld: joint %d at %.6f, v %.4g a %.4g j %.4g (ratios %.6f %.6f %.6f)\n", cycle, j,
                q[j], v, a, jerk, r[0], r[1], r[2]);
      ++st->violations;
      return;
    }
  }
}

static void push(double hist[3][6], const double q[6]) {
  memmove(hist[0], hist[1], 2 * sizeof hist[0]);
  memcpy(hist[2], q, sizeof hist[2]);
}

static void rest_at(double hist[3][6], const double q[6]) {
  for (int k = 0; k < 3; ++k) memcpy(hist[k], q, sizeof hist[k]);
}

static double distance(const double a[3], const double b[3]) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return sqrt(dx * dx + dy * dy + dz * dz);
}

static void sleep_until(const struct timespec *start, long i) {
  struct timespec due = *start;
  const double s = i * H;
  due.tv_sec += (time_t)s;
  due.tv_nsec += (long)((s - floor(s)) * 1e9);
  if (due.tv_nsec >= 1000000000L) {
    due.tv_nsec -= 1000000000L;
    due.tv_sec += 1;
  }
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &due, NULL);
}

int main(int argc, char **argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: soak synchronous|background N [SEED [-v]]\n");
    return 2;
  }
  const int background = strcmp(argv[1], "background") == 0;
  const long n = atol(argv[2]);
  rng_state = argc > 3 ? strtoull(argv[3], NULL, 10) : 1;
  const int verbose = argc > 4 && strcmp(argv[4], "-v") == 0;
  if (rng_state == 0) rng_state = 1;

  char config[64];
  snprintf(config, sizeof config, "mode = \"%s\"\n", background ? "background" : "synchronous");
  NmpcController *ctl = NULL;
  NmpcStatus s = nmpc_controller_new(config, &ctl);
  if (s != NMPC_OK) {
    fprintf(stderr, "nmpc_controller_new: %s\n", nmpc_status_str(s));
    return 1;
  }

  /* Start: the paper's start pose, first IK branch. */
  const double start_pose[16] = {-1, 0, 0, 0.110, 0, 1, 0, -0.350, 0, 0, -1, -0.405, 0, 0, 0, 1};
  double solutions[6 * NMPC_IK_MAX_SOLUTIONS], q[6], hist[3][6];
  size_t branches = 0;
  if (nmpc_ik(ctl, start_pose, solutions, &branches) != NMPC_OK) return 1;
  memcpy(q, solutions, sizeof q);
  rest_at(hist, q);
  s = nmpc_controller_reset(ctl, 0.0, q);
  if (s != NMPC_OK && s != NMPC_NO_PLAN) {
    fprintf(stderr, "reset: %s: %s\n", nmpc_status_str(s), nmpc_controller_last_error(ctl));
    return 1;
  }

  Stats st;
  memset(&st, 0, sizeof st);
  Obstacle obstacles[MAX_OBSTACLES];
  int n_obstacles = 0;
  double goal[16] = {0}, goal_p[3] = {0};
  int goal_active = 0, obstructed = 0, clear_window = 1;
  long win_degraded = 0, win_stopping = 0;
  long next_goal = 50, goal_end = -1, at_rest = 0, bad_burst = 0, bad_kind = 0;
  double t = 0.0;
  struct timespec wall;
  clock_gettime(CLOCK_MONOTONIC, &wall);

  for (long i = 0; i < n; ++i) {
    const double t_prev = t;
    t = i * H + (i > 0 ? uniform(-0.2, 0.2) * H : 0.0);
    if (t < t_prev) t = t_prev;
    if (background) sleep_until(&wall, i);

    double pose[16];
    nmpc_fk(ctl, q, pose);
    const double tool[3] = {pose[3], pose[7], pose[11]};

    /* The goal's window ends: reached? reachable? */
    if (goal_active && i == goal_end) {
      const int reachable = !obstructed;
      const double error = distance(tool, goal_p);
      st.goals_reachable += reachable;
      st.goals_obstructed += !reachable;
      if (reachable && error < 1e-3) ++st.goals_reached;
      if (!reachable && error < 1e-3) ++st.obstructed_reached;
      if (verbose)
        printf("  goal window ending at cycle %ld: %s, error %.3f mm, at rest for %ld cycles; %ld degraded, %ld "
               "stopping\n",
               i, reachable ? "reachable" : "obstructed", error * 1e3, at_rest, win_degraded, win_stopping);
      if (reachable && error >= 1e-3 && st.goals_reachable - st.goals_reached <= 5)
        fprintf(stderr, "cycle %ld: goal (%.3f, %.3f, %.3f) missed by %.2f mm\n", i, goal_p[0], goal_p[1], goal_p[2],
                error * 1e3);
      goal_active = 0;
      win_degraded = win_stopping = 0;
    }

    /* A new goal every 8 s: random joints inside the bounds, the tool pose there. */
    if (i == next_goal) {
      const double qg[6] = {uniform(-1.2, 1.2), uniform(-0.5, 0.5), uniform(0.9, 1.9),
                            uniform(-1.0, 1.0), uniform(0.4, 1.4), uniform(-1.0, 1.0)};
      nmpc_fk(ctl, qg, goal);
      const double duration = chance(0.25) ? 0.0 : uniform(1.0, 3.0);
      s = nmpc_controller_set_goal(ctl, goal, t, duration);
      add_status(&st, s);
      if (verbose)
        printf("  goal at cycle %ld: from q = [%.6f %.6f %.6f %.6f %.6f %.6f] to q = [%.6f %.6f %.6f %.6f %.6f "
               "%.6f] in %.3f s: %s\n",
               i, q[0], q[1], q[2], q[3], q[4], q[5], qg[0], qg[1], qg[2], qg[3], qg[4], qg[5], duration,
               nmpc_status_str(s));
      if (s == NMPC_OK) {
        ++st.goals_set;
        goal_active = 1;
        goal_p[0] = goal[3];
        goal_p[1] = goal[7];
        goal_p[2] = goal[11];
        goal_end = i + (long)(GOAL_WINDOW / H) - 1;
        obstructed = n_obstacles > 0;
      } else if (s == NMPC_ERR_UNREACHABLE || s == NMPC_ERR_PLANNER) {
        ++st.goals_refused;
      } else {
        fprintf(stderr, "cycle %ld: set_goal: %s: %s\n", i, nmpc_status_str(s), nmpc_controller_last_error(ctl));
        ++st.unexpected;
      }
      next_goal = i + (long)(GOAL_WINDOW / H);
      /* Half of the goal windows, at random, have no obstacles; the others get them in their
       * first 5 s (they live 1-3 s, so none outlives its window). */
      clear_window = chance(0.5);
    }

    /* Obstacles: appear, move, disappear; re-sent every cycle. */
    for (int k = 0; k < n_obstacles;) {
      if (t > obstacles[k].t_end) obstacles[k] = obstacles[--n_obstacles];
      else ++k;
    }
    if (!clear_window && i + (long)(3.0 / H) < next_goal && n_obstacles < MAX_OBSTACLES && chance(1.0 / 750.0)) {
      Obstacle o = {.s = {.center = {uniform(-0.9, 0.9), uniform(-0.9, 0.9), uniform(-0.5, 0.5)},
                          .velocity = {uniform(-0.05, 0.05), uniform(-0.05, 0.05), uniform(-0.05, 0.05)},
                          .radius = uniform(0.03, 0.1)},
                    .t_set = t,
                    .t_end = t + uniform(1.0, 3.0)};
      if (distance(o.s.center, tool) > 0.6 && (!goal_active || distance(o.s.center, goal_p) > 0.6)) {
        obstacles[n_obstacles++] = o;
        ++st.spawns;
        obstructed = 1;
      }
    }
    NmpcSphere now[MAX_OBSTACLES];
    for (int k = 0; k < n_obstacles; ++k) {
      now[k] = obstacles[k].s;
      const double dt = t - obstacles[k].t_set;
      for (int d = 0; d < 3; ++d) now[k].center[d] += obstacles[k].s.velocity[d] * dt;
    }
    s = nmpc_controller_set_obstacles(ctl, t, now, (size_t)n_obstacles);
    if (s != NMPC_OK) {
      fprintf(stderr, "cycle %ld: set_obstacles: %s: %s\n", i, nmpc_status_str(s), nmpc_controller_last_error(ctl));
      ++st.unexpected;
    }

    /* Height band: none, or a wide one. */
    if (chance(1.0 / 3000.0)) {
      const int none = chance(0.5);
      s = nmpc_controller_set_height_band(ctl, none ? -INFINITY : -0.9, none ? INFINITY : 1.2);
      ++st.bands;
      if (s != NMPC_OK) ++st.unexpected;
    }

    /* A reset while the arm rests (after a stop, say), at the command. It forgets the goal: a
     * goal not reached by then cannot be reached in its window any more. */
    if (at_rest > 100 && chance(1.0 / 3000.0)) {
      s = nmpc_controller_reset(ctl, t, q);
      add_status(&st, s);
      if (s != NMPC_OK && s != NMPC_NO_PLAN) ++st.unexpected;
      ++st.resets;
      rest_at(hist, q);
      if (goal_active && distance(tool, goal_p) >= 1e-3) obstructed = 1;
    }

    /* A solver stall (background mode). */
#ifdef NMPC_FAULT_INJECTION
    if (background && chance(1.0 / 4000.0)) {
      nmpc_test_stall_solver(ctl, uniform(0.1, 0.5));
      ++st.stalls;
    }
#endif

    /* A burst of bad input: 1-5 cycles. */
    if (bad_burst == 0 && i > WARM_UP && chance(1.0 / 1500.0)) {
      bad_burst = 1 + (long)uniform(0.0, 5.0);
      bad_kind = (long)uniform(0.0, 4.0);
    }
    double measured[6], out[6];
    memcpy(measured, q, sizeof measured);
    double t_call = t;
    const double *m = measured;
    double *o = out;
    NmpcStepInfo info, *info_p = &info;
    if (bad_burst > 0) {
      --bad_burst;
      ++st.bad_input;
      switch (bad_kind) {
        case 0: measured[1] = NAN; break;
        case 1: measured[4] = INFINITY; break;
        case 2: t_call = NAN; break;
        default: m = NULL; break;
      }
    }
    memset(&info, 0, sizeof info);
    heap_calls = 0;
    heap_counting = 1;
    s = nmpc_controller_step(ctl, t_call, m, o, info_p);
    heap_counting = 0;
    add_status(&st, s);
    if (i >= WARM_UP) {
      st.heap_calls += heap_calls;
      st.heap_steps += heap_calls > 0;
    }

    int delivered = 0;
    if (s == NMPC_OK || s == NMPC_DEGRADED) {
      delivered = 1;
    } else if (s == NMPC_ERR_INVALID_INPUT && bad_kind <= 1 && t_call == t) {
      /* A non-finite measurement is ignored and the command advances: the cell reads it. */
      if (nmpc_controller_command(ctl, out) == NMPC_OK) delivered = 1;
    } else if ((s == NMPC_ERR_INVALID_INPUT && t_call != t) || (s == NMPC_ERR_NULL && m == NULL)) {
      /* Nothing changed: the robot holds the last command (not a new command of the stream). */
    } else {
      if (st.unexpected < 5)
        fprintf(stderr, "cycle %ld: step: %s: %s\n", i, nmpc_status_str(s), nmpc_controller_last_error(ctl));
      ++st.unexpected;
    }
    if (delivered) {
      check(&st, hist, out, i);
      push(hist, out);
      int moved = 0;
      for (int j = 0; j < 6; ++j) moved |= fabs(out[j] - q[j]) > 1e-6;
      at_rest = moved ? 0 : at_rest + 1;
      memcpy(q, out, sizeof q);
      win_degraded += s == NMPC_DEGRADED;
      win_stopping += s != NMPC_ERR_INVALID_INPUT && (info.flags & NMPC_FLAG_STOPPING);
      if (s != NMPC_ERR_INVALID_INPUT && (info.flags & NMPC_FLAG_STOPPING)) {
        if (++st.stop_run > st.longest_stop) st.longest_stop = st.stop_run;
      } else if (s != NMPC_ERR_INVALID_INPUT) {
        st.stop_run = 0;
      }
    }
  }
  nmpc_controller_free(ctl);

  printf("soak %s, %ld cycles, seed %s\n", argv[1], n, argc > 3 ? argv[3] : "1");
  printf("  statuses:");
  for (int k = 0; k < 16; ++k)
    if (st.statuses[k]) printf(" %s %ld,", nmpc_status_str((NmpcStatus)k), st.statuses[k]);
  printf(" unexpected %ld\n", st.unexpected);
  printf("  faults injected: %ld bad-input cycles, %ld resets, %ld solver stalls, %ld obstacles, %ld band changes\n",
         st.bad_input, st.resets, st.stalls, st.spawns, st.bands);
  printf("  commands outside a limit: %ld (worst |v|, |a|, |j| / limit: %.4f %.4f %.4f)\n", st.violations,
         st.worst[0], st.worst[1], st.worst[2]);
  printf("  heap calls inside step() after %d cycles: %ld (in %ld steps)\n", WARM_UP, st.heap_calls, st.heap_steps);
  printf("  goals: %ld set, %ld refused by the planner; %ld reachable, %ld of them reached; %ld obstructed, %ld of "
         "them reached\n",
         st.goals_set, st.goals_refused, st.goals_reachable, st.goals_reached, st.goals_obstructed,
         st.obstructed_reached);
  printf("  longest stop: %ld cycles (%.3f s)\n", st.longest_stop, st.longest_stop * H);

  /* Safety: what the library promises whatever the machine's speed. */
  int failed = st.violations > 0 || st.unexpected > 0;
  /* Synchronous mode solves inside step(): IPOPT and MUMPS allocate there (docs/c-api.md). */
  if (background && st.heap_calls > 0) failed = 1;
  /* Goals: whether the solver kept up, which depends on the machine. SOAK_GOALS=report reports
   * the criterion without failing on it (CI's short run: a few reachable goals, on a shared
   * machine); the default judges it (the 10^6 run of docs/c-api.md). */
  const char *goals_mode = getenv("SOAK_GOALS");
  const int goals_judged = !(goals_mode && strcmp(goals_mode, "report") == 0);
  const int goals_met = st.goals_reached == st.goals_reachable;
  printf("  goal criterion (every reachable goal reached): %s%s\n", goals_met ? "met" : "NOT met",
         goals_judged ? "" : " (reported, not judged: SOAK_GOALS=report)");
  if (goals_judged && !goals_met) failed = 1;
  printf("  %s\n", failed ? "FAILED" : "passed");
  return failed;
}
