/* vec.h: 3-vectors. Each operation reports its flops to the counting build,
 * so code written with these helpers is counted without extra annotations.
 * Like a vector library of its own, the operations are defined in vec.c, so
 * every use is a function call. */
#ifndef VEC_H
#define VEC_H

#include "count.h"
#include "real.h"

typedef struct {
    real x, y, z;
} vec3;

static inline vec3 v3(real x, real y, real z) { return (vec3){x, y, z}; }

vec3 v3_add(vec3 a, vec3 b);
vec3 v3_sub(vec3 a, vec3 b);
vec3 v3_scale(vec3 a, real s);
vec3 v3_madd(vec3 a, vec3 b, real s);
vec3 v3_mul(vec3 a, vec3 b);
real v3_dot(vec3 a, vec3 b);
real v3_length2(vec3 a);
real v3_length(vec3 a);
vec3 v3_normalize(vec3 a);
vec3 v3_abs(vec3 a);
vec3 v3_max(vec3 a, real m);
real v3_max_component(vec3 a);
int v3_is_finite(vec3 a);

#endif
