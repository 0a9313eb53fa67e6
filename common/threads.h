/* threads.h: how many threads render() may use, and how many it used.
 *
 * The command line sets render_threads (--threads N); a stage that renders on one thread
 * (stages 1 to 7) ignores it and leaves render_threads_used at 1. A threaded stage (stage 8)
 * reads it and says in render_threads_used how many threads its render() ran. */
#ifndef THREADS_H
#define THREADS_H

extern int render_threads;      /* wanted; 0: threads_available() */
extern int render_threads_used; /* by the last render(); the JSON line's "threads" */

/* The CPUs this process may run on (its affinity mask, as taskset sets it), at least 1. */
int threads_available(void);

/* A knob of the per-tile cost heat map (bench/threads.py): built with -DTILE_COSTS, each
 * tile's time-stamp cycles and thread go to stderr; without it these are nothing, so a
 * lab's code names no clock and writes no file (the grader's static checks). */
#ifdef TILE_COSTS
#include <stdint.h>
#include <stdio.h>
#include "timing.h"
#define TILE_COST_START(c0) uint64_t c0 = cycles_now()
#define TILE_COST_REPORT(c0, x, y, thread)                                              \
    fprintf(stderr, "tile %d %d %llu %d\n", (x), (y),                                  \
            (unsigned long long)(cycles_now() - (c0)), (thread))
#else
#define TILE_COST_START(c0) ((void)0)
#define TILE_COST_REPORT(c0, x, y, thread) ((void)0)
#endif

#endif
