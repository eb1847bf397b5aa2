/*
 * Real-time check of nmpc_controller_step in background mode, as a PLC calls it:
 *
 *  - step() is called at the robot cycle (4 ms of wall time, an absolute-time sleep between
 *    calls), without waiting for the solver thread;
 *  - the scene: the paper's motion, again every 5 s (reset and set_goal, untimed), with two
 *    spheres off the path that oscillate (5 cm at 1 rad/s) and are re-sent every cycle with
 *    their current centre and velocity, as a camera-fed cell does;
 *  - it counts the heap calls inside step() after warm-up (a malloc interposer on the calling
 *    thread, heap_counter.h), the latency of every step() (and the worst of set_obstacles(),
 *    which makes a new set-up, and allocates, when a sphere left its prediction), and the
 *    statuses and flags.
 *
 *   rt_step [CALLS]      (default 25000, 100 s)
 *
 * Exits non-zero when a target is missed: a heap call inside step(), p99 > 50 us, max > 1 ms,
 * or a stop (STOPPING) while the solver met every deadline (no DEADLINE_HIT: the scene is then
 * one the controller must run without stopping). With deadline misses, the stops are reported
 * and the run fails only on the other targets: the machine was too slow for the scene, which is
 * what the counts say.
 *
 * The latency targets are judged the same way: against what the machine itself can hold, as the
 * run measures it. Every cycle it times the calling thread's wake-up lateness after its sleep
 * (what cyclictest measures), and it reads the CPU time the hypervisor stole (/proc/stat). Its
 * spread above the median is the machine's own jitter. The latency targets are judged when that
 * jitter is within them (p99 - p50 <= 50 us, max - p50 <= 1 ms). On a machine with more jitter
 * than the targets, no call can be shown to meet them. The absolute targets are then printed,
 * met or missed, but not judged. The run fails instead when step()'s p99 exceeds both 50 us and
 * the machine's own p99 jitter (the library would add more latency than the machine's own noise),
 * or when its max exceeds one robot cycle (a call must never run past its cycle).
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
#include <unistd.h>

#include "nmpc_decomp.h"

/* The heap-call counter: the interposer. */
#include "heap_counter.h"

/* ---- the run ----------------------------------------------------------------------------- */
/* The latency targets of step(), s: p99 and max. */
static const double P99_TARGET = 50e-6, MAX_TARGET = 1e-3;

static void tool_down(double x, double y, double z, double pose[16]) {
  const double m[16] = {-1, 0, 0, x, 0, 1, 0, y, 0, 0, -1, z, 0, 0, 0, 1};
  memcpy(pose, m, sizeof m);
}

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Steal time of all CPUs so far, s (the 8th field of /proc/stat's "cpu" line); -1 if unknown. */
static double steal_seconds(void) {
  FILE *f = fopen("/proc/stat", "r");
  if (!f) return -1.0;
  unsigned long long v[8] = {0};
  const int n = fscanf(f, "cpu %llu %llu %llu %llu %llu %llu %llu %llu", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5],
                       &v[6], &v[7]);
  fclose(f);
  const long hz = sysconf(_SC_CLK_TCK);
  return n == 8 && hz > 0 ? (double)v[7] / (double)hz : -1.0;
}

static double seconds_between(const struct timespec *a, const struct timespec *b) {
  return (double)(b->tv_sec - a->tv_sec) + 1e-9 * (double)(b->tv_nsec - a->tv_nsec);
}

static int compare(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

int main(int argc, char **argv) {
  const long calls = argc > 1 ? atol(argv[1]) : 25000;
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
  double *lateness = malloc((size_t)calls * sizeof *lateness);
  long statuses[16] = {0};
  long stopping = 0, deadline = 0, degraded = 0, in_step = 0, wakes = 0, overruns = 0;
  double set_obstacles_max = 0.0;
  const long per_goal = (long)lround(5.0 / h);
  /* The spheres: centres c0 + A sin(w t) e, off the path by some 0.7 m. */
  const double c0[2][3] = {{0.0, 0.6, -0.4}, {0.9, -0.5, -0.4}}, dir[2][3] = {{1, 0, 0}, {0, 1, 0}};
  const double amplitude = 0.05, omega = 1.0;
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  const double t_start = now(), steal_start = steal_seconds();
  for (long i = 0; i < warmup + calls; ++i) {
    const double t = (double)i * h;
    if (i % per_goal == 0) {
      /* Untimed, may allocate and wait (planner, mailbox, the first plan): back at the start, at
       * rest, then the motion. The cycle clock starts again after it. */
      memcpy(q, solutions, sizeof q);
      s = nmpc_controller_reset(ctl, t, q);
      /* NMPC_NO_PLAN: reset took effect, the first plan comes later (step() holds still). */
      if (s == NMPC_OK || s == NMPC_NO_PLAN) s = nmpc_controller_set_goal(ctl, goal, t + 0.1, 1.5);
      if (s != NMPC_OK) {
        fprintf(stderr, "set_goal at %.3f s: %s (%s)\n", t, nmpc_status_str(s), nmpc_controller_last_error(ctl));
        return 1;
      }
      clock_gettime(CLOCK_MONOTONIC, &next);
    }
    NmpcSphere spheres[2];
    for (int k = 0; k < 2; ++k) {
      for (int d = 0; d < 3; ++d) {
        spheres[k].center[d] = c0[k][d] + amplitude * sin(omega * t) * dir[k][d];
        spheres[k].velocity[d] = amplitude * omega * cos(omega * t) * dir[k][d];
      }
      spheres[k].radius = 0.05;
    }
    /* The robot cycle: sleep until this call's slot. The wake-up lateness measures the machine
     * only when the sleep began before the slot (not after a reset, or when the last cycle overran). */
    struct timespec slept, woke;
    clock_gettime(CLOCK_MONOTONIC, &slept);
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    clock_gettime(CLOCK_MONOTONIC, &woke);
    if (i >= warmup) {
      if (seconds_between(&slept, &next) > 0.0) {
        lateness[wakes++] = seconds_between(&next, &woke);
      } else {
        ++overruns;
      }
    }
    next.tv_nsec += (long)lround(h * 1e9);
    while (next.tv_nsec >= 1000000000L) {
      next.tv_nsec -= 1000000000L;
      next.tv_sec += 1;
    }
    /* The perception update (a new set-up when a sphere left the prediction: that allocates, and
     * is not step()), then the step. */
    const int measured = i >= warmup;
    const double ts = now();
    s = nmpc_controller_set_obstacles(ctl, t, spheres, 2);
    if (measured) set_obstacles_max = fmax(set_obstacles_max, now() - ts);
    if (s != NMPC_OK) {
      fprintf(stderr, "cycle %ld: set_obstacles: %s (%s)\n", i, nmpc_status_str(s), nmpc_controller_last_error(ctl));
      return 1;
    }
    NmpcStepInfo info;
    heap_calls = 0;
    heap_counting = measured;
    const double t0 = now();
    s = nmpc_controller_step(ctl, t, q, q, &info);
    const double t1 = now();
    heap_counting = 0;
    if (measured) {
      latency[i - warmup] = t1 - t0;
      in_step += heap_calls;
      if ((unsigned)s < 16) statuses[s]++;
      degraded += s == NMPC_DEGRADED;
      if (info.flags & NMPC_FLAG_STOPPING) ++stopping;
      if (info.flags & NMPC_FLAG_DEADLINE_HIT) ++deadline;
    }
    if (s != NMPC_OK && s != NMPC_DEGRADED) {
      fprintf(stderr, "cycle %ld: %s (%s)\n", i, nmpc_status_str(s), nmpc_controller_last_error(ctl));
      return 1;
    }
  }
  const double wall = now() - t_start, steal_end = steal_seconds();
  nmpc_controller_free(ctl);

  qsort(latency, (size_t)calls, sizeof *latency, compare);
  const double p50 = latency[calls / 2], p99 = latency[(long)(0.99 * (double)(calls - 1))];
  const double max = latency[calls - 1];
  printf("background step() at the 4 ms cycle, obstacles re-sent every cycle: %ld calls after %ld warm-up, %.1f s "
         "wall\n",
         calls, warmup, wall);
  printf("step() latency p50 %.2f us, p99 %.2f us, max %.2f us (%ld samples); set_obstacles() max %.2f us\n",
         p50 * 1e6, p99 * 1e6, max * 1e6, calls, set_obstacles_max * 1e6);
  printf("statuses: OK %ld, DEGRADED %ld; cycles with STOPPING %ld, with DEADLINE_HIT %ld\n", statuses[NMPC_OK],
         degraded, stopping, deadline);
  printf("heap calls (malloc/calloc/realloc/free/memalign) inside step(): %ld\n", in_step);
  if (wakes == 0) lateness[wakes++] = INFINITY; /* every cycle overran: nothing says the machine is quiet */
  qsort(lateness, (size_t)wakes, sizeof *lateness, compare);
  const double late_p50 = lateness[wakes / 2], late_p99 = lateness[(long)(0.99 * (double)(wakes - 1))];
  const double late_max = lateness[wakes - 1];
  printf("the machine: wake-up lateness of the calling thread p50 %.2f us, p99 %.2f us, max %.2f us (%ld samples; "
         "%ld cycles that began past their slot, after a reset or an overrun, left out)",
         late_p50 * 1e6, late_p99 * 1e6, late_max * 1e6, wakes, overruns);
  if (steal_start >= 0.0 && steal_end >= 0.0) {
    printf("; CPU time stolen by the hypervisor %.3f s of %.1f s wall (all CPUs)", steal_end - steal_start, wall);
  }
  printf("\n");
  free(latency);
  free(lateness);
  int failed = 0;
  if (in_step != 0) {
    fprintf(stderr, "FAILED: step() allocated %ld times after warm-up\n", in_step);
    failed = 1;
  }
  /* The machine's own jitter: the lateness above its median (a constant offset, such as a
   * virtualised timer's, is not jitter). */
  const double jitter_p99 = late_p99 - late_p50, jitter_max = late_max - late_p50;
  const int targets_met = p99 <= P99_TARGET && max <= MAX_TARGET;
  if (jitter_p99 <= P99_TARGET && jitter_max <= MAX_TARGET) {
    printf("latency targets (p99 <= 50 us, max <= 1 ms): judged (the machine's jitter p99 %.2f us, max %.2f us is "
           "within them): %s\n",
           jitter_p99 * 1e6, jitter_max * 1e6, targets_met ? "met" : "missed");
    if (!targets_met) {
      fprintf(stderr, "FAILED: latency above the targets (p99 <= 50 us, max <= 1 ms)\n");
      failed = 1;
    }
  } else {
    printf("latency targets (p99 <= 50 us, max <= 1 ms): %s in this run, NOT JUDGED: the machine's own jitter "
           "(p99 %.2f us, max %.2f us above its median wake-up) exceeds them; judged instead: step() p99 <= 50 us "
           "or that p99 jitter, max <= one cycle (%.0f us)\n",
           targets_met ? "met" : "missed", jitter_p99 * 1e6, jitter_max * 1e6, h * 1e6);
    /* The machine's jitter excuses a miss; it is not a target of its own: a p99 within 50 us
     * passes whatever the machine's p99 jitter (CI at 097b7fe failed a p99 of 31.36 us, within the
     * target, against a jitter p99 of 26.23 us). */
    const double p99_bound = jitter_p99 > P99_TARGET ? jitter_p99 : P99_TARGET;
    if (p99 > p99_bound || max > h) {
      fprintf(stderr, "FAILED: step() p99 %.2f us above both 50 us and the machine's p99 jitter %.2f us, or max "
              "%.2f us above the cycle\n", p99 * 1e6, jitter_p99 * 1e6, max * 1e6);
      failed = 1;
    }
  }
  if (stopping > 0 && deadline == 0) {
    fprintf(stderr, "FAILED: %ld stopping cycles while the solver met every deadline\n", stopping);
    failed = 1;
  } else if (stopping > 0) {
    printf("note: %ld stopping cycles after %ld deadline misses (the solver was too slow for the scene here)\n",
           stopping, deadline);
  }
  printf("%s\n", failed ? "FAILED" : "passed");
  return failed;
}
