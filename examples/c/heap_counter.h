/*
 * A heap-call counter for the real-time checks (examples/c/rt_step.c, ci/soak.c).
 *
 * It interposes malloc, calloc, realloc, free and the aligned allocators in the executable that
 * includes it (include it in exactly one translation unit). It therefore sees every allocation
 * of the process: Rust's, IPOPT's, MUMPS', libc's. It counts only on the calling thread, and only
 * while that thread has raised `heap_counting`:
 *
 *     heap_calls = 0; heap_counting = 1;
 *     nmpc_controller_step(...);
 *     heap_counting = 0;          // heap_calls: the heap calls made inside step()
 *
 * glibc only: it forwards to glibc's __libc_* entry points.
 */
#ifndef NMPC_HEAP_COUNTER_H
#define NMPC_HEAP_COUNTER_H

#include <stddef.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);
extern void __libc_free(void *);

static __thread int heap_counting;
static __thread long heap_calls;

#define HEAP_COUNT()                 \
  do {                               \
    if (heap_counting) ++heap_calls; \
  } while (0)

void *malloc(size_t n) {
  HEAP_COUNT();
  return __libc_malloc(n);
}
void *calloc(size_t n, size_t m) {
  HEAP_COUNT();
  return __libc_calloc(n, m);
}
void *realloc(void *p, size_t n) {
  HEAP_COUNT();
  return __libc_realloc(p, n);
}
void free(void *p) {
  HEAP_COUNT();
  __libc_free(p);
}
void *memalign(size_t a, size_t n) {
  HEAP_COUNT();
  return __libc_memalign(a, n);
}
void *aligned_alloc(size_t a, size_t n) {
  HEAP_COUNT();
  return __libc_memalign(a, n);
}
int posix_memalign(void **p, size_t a, size_t n) {
  HEAP_COUNT();
  void *r = __libc_memalign(a, n);
  if (!r) return 12; /* ENOMEM */
  *p = r;
  return 0;
}

#endif
