/* step_bound.h: an upper bound of the next step's nearest distance, for the
 * early termination of stages 4 and up.
 *
 * The scene's distance is 1-Lipschitz (each sd_* is an exact distance, and so
 * is their minimum): moving the point by d changes it by at most d. After a
 * step of d from a point whose nearest surface is d away, that surface is at
 * most 2d away, so the next search can skip every shape whose enclosing sphere
 * is further than 2d before it has evaluated any shape exactly. The slack
 * covers rounding; a search that finds nothing below its bound searches again
 * without one, so the bound never changes a result. */
#ifndef STEP_BOUND_H
#define STEP_BOUND_H

#include "real.h"

static inline real next_step_bound(real step)
{
#ifdef NO_STEP_BOUND /* a knob to measure what the bound is worth: search from infinity */
    (void)step;
    return INFINITY;
#else
    return (2 + (real)0x1p-10) * step;
#endif
}

#endif
