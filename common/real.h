/* real.h: the scalar type of the renderer and type-generic maths.
 *
 * Every stage renders in single precision (`real` is float). A build with
 * -DREAL_DOUBLE turns the whole renderer to double precision: the bench uses
 * that build of stage 1 as its high-accuracy reference. <tgmath.h> makes
 * sqrt(), fabs(), pow() ... pick the float or double version from their
 * argument, so the same source serves both. */
#ifndef REAL_H
#define REAL_H

#include <stdint.h>
#include <string.h>
#include <tgmath.h>

#ifdef REAL_DOUBLE
typedef double real;
#define REAL_NAME "double"
#define REAL_EPSILON 0x1p-52 /* the spacing of reals at 1 */
#else
typedef float real;
#define REAL_NAME "float"
#define REAL_EPSILON 0x1p-23f
#endif

static inline real real_min(real a, real b) { return a < b ? a : b; }
static inline real real_max(real a, real b) { return a > b ? a : b; }
static inline real real_clamp(real x, real lo, real hi) { return real_min(real_max(x, lo), hi); }

/* Finite test on the bits: -ffast-math lets the compiler assume isfinite() is
 * true and delete the check, but it cannot delete an integer comparison. */
static inline int real_is_finite(real x)
{
#ifdef REAL_DOUBLE
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return ((b >> 52) & 0x7ff) != 0x7ff;
#else
    uint32_t b;
    memcpy(&b, &x, sizeof b);
    return ((b >> 23) & 0xff) != 0xff;
#endif
}

#endif
