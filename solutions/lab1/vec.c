/* vec.c: the 3-vector operations declared in vec.h. */
#include "vec.h"

vec3 v3_add(vec3 a, vec3 b)
{
    FLOPS(ADD, 3);
    return v3(a.x + b.x, a.y + b.y, a.z + b.z);
}

vec3 v3_sub(vec3 a, vec3 b)
{
    FLOPS(ADD, 3);
    return v3(a.x - b.x, a.y - b.y, a.z - b.z);
}

vec3 v3_scale(vec3 a, real s)
{
    FLOPS(MUL, 3);
    return v3(a.x * s, a.y * s, a.z * s);
}

vec3 v3_madd(vec3 a, vec3 b, real s)
{
    FLOPS_MADD(3);
    return v3(a.x + b.x * s, a.y + b.y * s, a.z + b.z * s);
}

vec3 v3_mul(vec3 a, vec3 b)
{
    FLOPS(MUL, 3);
    return v3(a.x * b.x, a.y * b.y, a.z * b.z);
}

real v3_dot(vec3 a, vec3 b)
{
    FLOPS(MUL, 1);
    FLOPS_MADD(2);
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

real v3_length2(vec3 a)
{
    return v3_dot(a, a);
}

real v3_length(vec3 a)
{
    FLOPS(SQRT, 1);
    return sqrt(v3_dot(a, a));
}

vec3 v3_normalize(vec3 a)
{
    real len = v3_length(a);
    FLOPS(DIV, 1);
    return v3_scale(a, 1 / len);
}

vec3 v3_abs(vec3 a)
{
    FLOPS(OTHER, 3);
    return v3(fabs(a.x), fabs(a.y), fabs(a.z));
}

vec3 v3_max(vec3 a, real m)
{
    FLOPS(CMP, 3);
    return v3(real_max(a.x, m), real_max(a.y, m), real_max(a.z, m));
}

real v3_max_component(vec3 a)
{
    FLOPS(CMP, 2);
    return real_max(a.x, real_max(a.y, a.z));
}

int v3_is_finite(vec3 a)
{
    return real_is_finite(a.x) && real_is_finite(a.y) && real_is_finite(a.z);
}
