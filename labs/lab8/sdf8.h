/* sdf8.h: the exact distance functions of sdf.h, eight shapes at a time.
 *
 * Same invariant as the sd_* family: each lane is the exact signed distance
 * of its shape at its object-space point. Branches become blends: every lane
 * computes both sides and keeps its own. The formulas follow sdf.h step by
 * step, so lanes equal the scalar results up to rounding (FMA contraction). */
#ifndef SDF8_H
#define SDF8_H

#include <immintrin.h>

#include "count.h"

typedef __m256 f8;

#define FLOPS8(kind, n) FLOPS(kind, 8 * (n))

static inline f8 f8_set(float x) { return _mm256_set1_ps(x); }
static inline f8 f8_load(const float *p) { return _mm256_load_ps(p); }
static inline f8 f8_abs(f8 x) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), x); }
static inline f8 f8_lt(f8 a, f8 b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
static inline f8 f8_select(f8 mask, f8 if_true, f8 if_false)
{
    return _mm256_blendv_ps(if_false, if_true, mask);
}

/* x*x + y*y + z*z */
static inline f8 f8_length2(f8 x, f8 y, f8 z)
{
    FLOPS8(MUL, 1);
    FLOPS8(FMA, 2);
    return _mm256_fmadd_ps(z, z, _mm256_fmadd_ps(y, y, _mm256_mul_ps(x, x)));
}

static inline f8 sd8_plane(f8 x, f8 y, f8 z, f8 nx, f8 ny, f8 nz, f8 displacement)
{
    FLOPS8(MUL, 1);
    FLOPS8(FMA, 2);
    FLOPS8(ADD, 1);
    f8 dot = _mm256_fmadd_ps(nz, z, _mm256_fmadd_ps(ny, y, _mm256_mul_ps(nx, x)));
    return _mm256_sub_ps(dot, displacement);
}

static inline f8 sd8_sphere(f8 x, f8 y, f8 z, f8 radius)
{
    FLOPS8(SQRT, 1);
    FLOPS8(ADD, 1);
    return _mm256_sub_ps(_mm256_sqrt_ps(f8_length2(x, y, z)), radius);
}

static inline f8 sd8_box(f8 x, f8 y, f8 z, f8 ex, f8 ey, f8 ez)
{
    f8 qx = _mm256_sub_ps(f8_abs(x), ex), qy = _mm256_sub_ps(f8_abs(y), ey);
    f8 qz = _mm256_sub_ps(f8_abs(z), ez), zero = _mm256_setzero_ps();
    f8 outside = _mm256_sqrt_ps(f8_length2(_mm256_max_ps(qx, zero), _mm256_max_ps(qy, zero),
                                           _mm256_max_ps(qz, zero)));
    f8 inside = _mm256_min_ps(_mm256_max_ps(qx, _mm256_max_ps(qy, qz)), zero);
    FLOPS8(OTHER, 3);
    FLOPS8(ADD, 4);
    FLOPS8(CMP, 6);
    FLOPS8(SQRT, 1);
    return _mm256_add_ps(outside, inside);
}

static inline f8 sd8_torus(f8 x, f8 y, f8 z, f8 r1, f8 r2)
{
    f8 qx = _mm256_sub_ps(_mm256_sqrt_ps(_mm256_fmadd_ps(z, z, _mm256_mul_ps(x, x))), r1);
    f8 len = _mm256_sqrt_ps(_mm256_fmadd_ps(y, y, _mm256_mul_ps(qx, qx)));
    FLOPS8(MUL, 2);
    FLOPS8(FMA, 2);
    FLOPS8(SQRT, 2);
    FLOPS8(ADD, 2);
    return _mm256_sub_ps(len, r2);
}

static inline f8 sd8_cone(f8 x, f8 y, f8 z, f8 r1, f8 r2, f8 h)
{
    f8 zero = _mm256_setzero_ps(), one = f8_set(1);
    f8 qx = _mm256_sqrt_ps(_mm256_fmadd_ps(z, z, _mm256_mul_ps(x, x))), qy = y;
    f8 k2x = _mm256_sub_ps(r2, r1), k2y = _mm256_add_ps(h, h);
    /* ca: to the nearer cap disc */
    f8 cap_r = f8_select(f8_lt(qy, zero), r1, r2);
    f8 cax = _mm256_sub_ps(qx, _mm256_min_ps(qx, cap_r));
    f8 cay = _mm256_sub_ps(f8_abs(qy), h);
    /* cb: to the slant side, clamped to the segment between the rims */
    f8 num = _mm256_fmadd_ps(_mm256_sub_ps(h, qy), k2y, _mm256_mul_ps(_mm256_sub_ps(r2, qx), k2x));
    f8 den = _mm256_fmadd_ps(k2y, k2y, _mm256_mul_ps(k2x, k2x));
    f8 u = _mm256_min_ps(_mm256_max_ps(_mm256_div_ps(num, den), zero), one);
    f8 cbx = _mm256_fmadd_ps(k2x, u, _mm256_sub_ps(qx, r2));
    f8 cby = _mm256_fmadd_ps(k2y, u, _mm256_sub_ps(qy, h));
    f8 inside = _mm256_and_ps(f8_lt(cbx, zero), f8_lt(cay, zero));
    f8 d2 = _mm256_min_ps(_mm256_fmadd_ps(cay, cay, _mm256_mul_ps(cax, cax)),
                          _mm256_fmadd_ps(cby, cby, _mm256_mul_ps(cbx, cbx)));
    f8 d = _mm256_sqrt_ps(d2);
    FLOPS8(MUL, 5);
    FLOPS8(FMA, 6);
    FLOPS8(ADD, 9);
    FLOPS8(DIV, 1);
    FLOPS8(SQRT, 2);
    FLOPS8(CMP, 7);
    FLOPS8(OTHER, 2);
    return f8_select(inside, _mm256_sub_ps(zero, d), d);
}

static inline f8 sd8_octahedron(f8 x, f8 y, f8 z, f8 s)
{
    f8 ax = f8_abs(x), ay = f8_abs(y), az = f8_abs(z), three = f8_set(3);
    f8 m = _mm256_sub_ps(_mm256_add_ps(_mm256_add_ps(ax, ay), az), s);
    /* the face region of each lane, as in sd_octahedron's if-chain */
    f8 in_x = f8_lt(_mm256_mul_ps(three, ax), m);
    f8 in_y = _mm256_andnot_ps(in_x, f8_lt(_mm256_mul_ps(three, ay), m));
    f8 in_z = _mm256_andnot_ps(_mm256_or_ps(in_x, in_y), f8_lt(_mm256_mul_ps(three, az), m));
    f8 on_face = _mm256_andnot_ps(_mm256_or_ps(in_x, _mm256_or_ps(in_y, in_z)),
                                  _mm256_castsi256_ps(_mm256_set1_epi32(-1)));
    /* q = p permuted so that the lane's region is the x one */
    f8 qx = f8_select(in_x, ax, f8_select(in_y, ay, az));
    f8 qy = f8_select(in_x, ay, f8_select(in_y, az, ax));
    f8 qz = f8_select(in_x, az, f8_select(in_y, ax, ay));
    f8 k = _mm256_mul_ps(f8_set(0.5f), _mm256_add_ps(_mm256_sub_ps(qz, qy), s));
    k = _mm256_min_ps(_mm256_max_ps(k, _mm256_setzero_ps()), s);
    f8 edge = _mm256_sqrt_ps(f8_length2(qx, _mm256_add_ps(_mm256_sub_ps(qy, s), k),
                                        _mm256_sub_ps(qz, k)));
    f8 face = _mm256_mul_ps(m, f8_set(0.57735027f));
    FLOPS8(OTHER, 3);
    FLOPS8(ADD, 7);
    FLOPS8(MUL, 5);
    FLOPS8(CMP, 5);
    FLOPS8(SQRT, 1);
    return f8_select(on_face, face, edge);
}

#endif
