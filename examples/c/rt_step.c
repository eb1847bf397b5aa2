/*
 * Real-time proof of nmpc_controller_step in background mode:
 *
 * 1. zero heap allocations per step after warm-up, counted by a malloc/free interposer in this
 *    executable (it sees every allocation of the process: Rust's, IPOPT's, MUMPS', libc's), on
 *    the calling thread only (a thread-local flag is raised around each step());
 * 2. the latency of every step() call, p50 / p99 / max, over CALLS calls.
 *
 *   rt_step [CALLS]      (default 100000; exits non-zero on any allocation in step())
 *
 * The paper's motion runs again every 5 s of controller time (1.5 s of motion, then rest; the
 * reset to the start and set_goal are outside the measurement). To run 100,000 cycles in well under 400 s, the loop does not sleep
 * 4 ms between calls: before each timed call it waits, untimed, until the plans reach 24 cycles
 * (96 ms, all but a cycle of the fine horizon) beyond the last command (nmpc_controller_lead):
 * the steps then wait for the solver thread once per plan, where a real 4 ms cycle finds it.
 */
#define _GNU_SOURCE
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdint.h>
#include <sys/mman.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "nmpc_decomp.h"

/* The heap-call counter: the interposer. */
#include "heap_counter.h"

/* ---- the run ----------------------------------------------------------------------------- */
static void tool_down(double x, double y, double z, double pose[16]) {
  const double m[16] = {-1, 0, 0, x, 0, 1, 0, y, 0, 0, -1, z, 0, 0, 0, 1};
  memcpy(pose, m, sizeof m);
}

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int compare(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

int main(int argc, char **argv) {
  const long calls = argc > 1 ? atol(argv[1]) : 100000;
  const long warmup = 1000;
  NmpcController *ctl = NULL;
  NmpcStatus s = nmpc_controller_new("mode = \"background\"\n", &ctl);
  if (s != NMPC_OK) {
    fprintf(stderr, "new: %s\n", nmpc_status_str(s));
    return 1;
  }
  double start[16], goal[16], solutions[48], q[6], h = 0.0;
  size_t n = 0;
  tool_down(0.110, -0.350, -0.405, start);
  tool_down(0.780, 0.390, -0.405, goal);
  nmpc_ik(ctl, start, solutions, &n);
  memcpy(q, solutions, sizeof q);
  nmpc_controller_cycle(ctl, &h);

  /* As a PLC runs its cycle: locked memory and a real-time priority for the calling thread (best
   * effort: needs CAP_SYS_NICE / root). Set after nmpc_controller_new, so the solver thread keeps
   * the normal policy. */
  const int locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  struct sched_param prio = {.sched_priority = 80};
  const int fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &prio) == 0;
  printf("calling thread: SCHED_FIFO 80 %s, mlockall %s\n", fifo ? "on" : "unavailable",
         locked ? "on" : "unavailable");

  /* The interposer must see the library's allocations, or a zero below proves nothing. */
  heap_counting = 1;
  nmpc_config_check("[controller]\ncycle = 0.004\n", NULL, 0);
  heap_counting = 0;
  if (heap_calls == 0) {
    fprintf(stderr, "FAILED: the interposer does not see the library's allocations\n");
    return 1;
  }
  printf("interposer self-check: %ld heap calls seen in nmpc_config_check\n", heap_calls);
  heap_calls = 0;

  double *latency = malloc((size_t)calls * sizeof *latency);
  long statuses[16] = {0};
  long stopping = 0, deadline = 0;
  long in_step = 0, per_goal = (long)lround(5.0 / h);
  const double t_start = now();
  for (long i = 0; i < warmup + calls; ++i) {
    const double t = (double)i * h;
    if (i % per_goal == 0) {
      /* Untimed, may allocate (planner, mailbox): back at the start, at rest, then the motion. */
      memcpy(q, solutions, sizeof q);
      s = nmpc_controller_reset(ctl, t, q);
      /* NMPC_NO_PLAN: reset took effect, the first plan comes later (step() holds still). */
      if (s == NMPC_OK || s == NMPC_NO_PLAN) s = nmpc_controller_set_goal(ctl, goal, t + 0.1, 1.5);
      if (s != NMPC_OK) {
        fprintf(stderr, "set_goal at %.3f s: %s (%s)\n", t, nmpc_status_str(s), nmpc_controller_last_error(ctl));
        return 1;
      }
    }
    double lead = 0.0;
    for (int spin = 0; spin < 200000; ++spin) {
      nmpc_controller_lead(ctl, &lead);
      if (lead >= 24.0 * h - 1e-9) break;
      struct timespec nap = {0, 20000};
      nanosleep(&nap, NULL);
    }
    NmpcStepInfo info;
    const int measured = i >= warmup;
    heap_counting = measured;
    const double t0 = now();
    s = nmpc_controller_step(ctl, t, q, q, &info);
    const double t1 = now();
    heap_counting = 0;
    if (measured) {
      latency[i - warmup] = t1 - t0;
      in_step = heap_calls;
    }
    if ((unsigned)s < 16) statuses[s]++;
    if (info.flags & NMPC_FLAG_STOPPING) ++stopping;
    if (info.flags & NMPC_FLAG_DEADLINE_HIT) ++deadline;
    if (s != NMPC_OK && s != NMPC_DEGRADED) {
      fprintf(stderr, "step %ld: %s (%s)\n", i, nmpc_status_str(s), nmpc_controller_last_error(ctl));
      return 1;
    }
  }
  const double wall = now() - t_start;
  nmpc_controller_free(ctl);

  qsort(latency, (size_t)calls, sizeof *latency, compare);
  const double p50 = latency[calls / 2], p99 = latency[(long)(0.99 * (double)(calls - 1))];
  const double max = latency[calls - 1];
  printf("background step(): %ld calls after %ld warm-up, %.1f s wall\n", calls, warmup, wall);
  printf("latency p50 %.2f us, p99 %.2f us, max %.2f us\n", p50 * 1e6, p99 * 1e6, max * 1e6);
  printf("statuses: OK %ld, DEGRADED %ld (cycles with STOPPING: %ld, with DEADLINE_HIT: %ld)\n",
         statuses[NMPC_OK], statuses[NMPC_DEGRADED], stopping, deadline);
  printf("heap calls (malloc/calloc/realloc/free/memalign) inside step(): %ld\n", in_step);
  free(latency);
  if (in_step != 0) {
    fprintf(stderr, "FAILED: step() allocated %ld times after warm-up\n", in_step);
    return 1;
  }
  if (p99 > 50e-6 || max > 1e-3) printf("note: above the targets (p99 <= 50 us, max <= 1 ms)\n");
  return 0;
}
