/* vec.h: 3-vectors, inline. Each operation reports its flops to the counting
 * build, so code written with these helpers is counted without extra
 * annotations. Being static inline in a header, every call compiles to the
 * arithmetic itself. */
#ifndef VEC_H
#define VEC_H

#include "count.h"
#include "real.h"

typedef struct {
    real x, y, z;
} vec3;

static inline vec3 v3(real x, real y, real z) { return (vec3){x, y, z}; }

static inline vec3 v3_add(vec3 a, vec3 b)
{
    FLOPS(ADD, 3);
    return v3(a.x + b.x, a.y + b.y, a.z + b.z);
}

static inline vec3 v3_sub(vec3 a, vec3 b)
{
    FLOPS(ADD, 3);
    return v3(a.x - b.x, a.y - b.y, a.z - b.z);
}

static inline vec3 v3_scale(vec3 a, real s)
{
    FLOPS(MUL, 3);
    return v3(a.x * s, a.y * s, a.z * s);
}

/* a + b * s, the point on a ray */
static inline vec3 v3_madd(vec3 a, vec3 b, real s)
{
    FLOPS_MADD(3);
    return v3(a.x + b.x * s, a.y + b.y * s, a.z + b.z * s);
}

/* component-wise product (colours) */
static inline vec3 v3_mul(vec3 a, vec3 b)
{
    FLOPS(MUL, 3);
    return v3(a.x * b.x, a.y * b.y, a.z * b.z);
}

static inline real v3_dot(vec3 a, vec3 b)
{
    FLOPS(MUL, 1);
    FLOPS_MADD(2);
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

static inline real v3_length2(vec3 a) { return v3_dot(a, a); }

static inline real v3_length(vec3 a)
{
    FLOPS(SQRT, 1);
    return sqrt(v3_dot(a, a));
}

static inline vec3 v3_normalize(vec3 a)
{
    real len = v3_length(a);
    FLOPS(DIV, 1);
    return v3_scale(a, 1 / len);
}

static inline vec3 v3_abs(vec3 a)
{
    FLOPS(OTHER, 3);
    return v3(fabs(a.x), fabs(a.y), fabs(a.z));
}

static inline vec3 v3_max(vec3 a, real m)
{
    FLOPS(CMP, 3);
    return v3(real_max(a.x, m), real_max(a.y, m), real_max(a.z, m));
}

static inline real v3_max_component(vec3 a)
{
    FLOPS(CMP, 2);
    return real_max(a.x, real_max(a.y, a.z));
}

static inline int v3_is_finite(vec3 a)
{
    return real_is_finite(a.x) && real_is_finite(a.y) && real_is_finite(a.z);
}

#endif
