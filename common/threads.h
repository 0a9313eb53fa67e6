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

#endif
