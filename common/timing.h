/* timing.h: wall-clock seconds, the process's CPU seconds and the CPU's time-stamp
 * counter. */
#ifndef TIMING_H
#define TIMING_H

#include <stdint.h>
#include <time.h>

static inline double seconds_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* User + system CPU time of the whole process (every thread), the clock the grader
 * reads (wait4's user + system time). Unlike the wall clock it does not count the time
 * other processes get on the core. */
static inline double cpu_seconds_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
/* Reference cycles of the time-stamp counter (constant rate, not core clock). */
static inline uint64_t cycles_now(void) { return __rdtsc(); }
#else
/* No portable cycle counter: nanoseconds stand in for cycles. */
static inline uint64_t cycles_now(void) { return (uint64_t)(seconds_now() * 1e9); }
#endif

#endif
