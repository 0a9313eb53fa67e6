/* sdf.h: distance functions and normals, inline, one shape at a time: for the
 * distance of one object and for normals (the march uses sdf8.h, eight at a time).
 *
 * Invariant of the sd_* family: each returns the EXACT signed Euclidean
 * distance from a point p in the shape's object space to its surface:
 * negative inside, zero on the surface, positive outside, and never changing
 * faster than the point moves (|d(p) - d(q)| <= |p - q|). The formulas are
 * Inigo Quilez's exact ones. Object space: centred at the origin, unrotated;
 * the torus ring and the cone axis follow y. One caveat: inside a spindle
 * torus (r1 < r2, where the tube overlaps itself) sd_torus is only a bound
 * (never too far, sometimes too near), which sphere tracing tolerates.
 *
 * Being static inline in a header, they are compiled into every loop that
 * calls them: no call, and the constants of a kind stay in registers. */
#ifndef SDF_H
#define SDF_H

#include "scene.h"

static inline real sd_plane(vec3 p, vec3 normal, real displacement)
{
    FLOPS(ADD, 1);
    return v3_dot(normal, p) - displacement;
}

static inline real sd_sphere(vec3 p, real radius)
{
    FLOPS(ADD, 1);
    return v3_length(p) - radius;
}

static inline real sd_box(vec3 p, vec3 extents)
{
    vec3 q = v3_sub(v3_abs(p), extents);
    real outside = v3_length(v3_max(q, 0)); /* distance from the box when outside */
    real inside = real_min(v3_max_component(q), 0); /* minus depth when inside */
    FLOPS(CMP, 1);
    FLOPS(ADD, 1);
    return outside + inside;
}

static inline real sd_torus(vec3 p, real r1, real r2)
{
    /* q: the point in the half-plane through the y axis and p, relative to the
     * ring's centre line */
    real qx = sqrt(p.x * p.x + p.z * p.z) - r1;
    FLOPS(MUL, 1);
    FLOPS_MADD(1);
    FLOPS(SQRT, 2);
    FLOPS(ADD, 2);
    FLOPS_MADD(1);
    FLOPS(MUL, 1);
    return sqrt(qx * qx + p.y * p.y) - r2;
}

static inline real sd_cone(vec3 p, real r1, real r2, real h)
{
    /* 2D problem in (radius, height): q; k1 the top rim, k2 the slant edge */
    real qx = sqrt(p.x * p.x + p.z * p.z), qy = p.y;
    real k2x = r2 - r1, k2y = 2 * h;
    /* ca: to the nearer cap disc */
    real cax = qx - real_min(qx, qy < 0 ? r1 : r2), cay = fabs(qy) - h;
    /* cb: to the slant side, clamped to the segment between the rims */
    real u = ((r2 - qx) * k2x + (h - qy) * k2y) / (k2x * k2x + k2y * k2y);
    u = real_clamp(u, 0, 1);
    real cbx = qx - r2 + k2x * u, cby = qy - h + k2y * u;
    real sign = (cbx < 0 && cay < 0) ? -1 : 1; /* inside both the slab and the slant */
    real d2 = real_min(cax * cax + cay * cay, cbx * cbx + cby * cby);
    FLOPS(MUL, 5);
    FLOPS_MADD(6);
    FLOPS(ADD, 9);
    FLOPS(DIV, 1);
    FLOPS(SQRT, 2);
    FLOPS(CMP, 7);
    FLOPS(OTHER, 1);
    return sign * sqrt(d2);
}

static inline real sd_octahedron(vec3 p, real s)
{
    p = v3_abs(p); /* one octant is enough by symmetry */
    real m = p.x + p.y + p.z - s;
    FLOPS(ADD, 3);
    FLOPS(CMP, 3);
    FLOPS(MUL, 3);
    vec3 q;
    /* find the face region: the coordinate that is "outside" the face plane */
    if (3 * p.x < m)
        q = p;
    else if (3 * p.y < m)
        q = v3(p.y, p.z, p.x);
    else if (3 * p.z < m)
        q = v3(p.z, p.x, p.y);
    else {
        FLOPS(MUL, 1);
        return m * (real)0.57735027; /* inside the face's prism: plane distance */
    }
    real k = real_clamp((real)0.5 * (q.z - q.y + s), 0, s);
    FLOPS(ADD, 4);
    FLOPS(MUL, 1);
    FLOPS(CMP, 2);
    return v3_length(v3(q.x, q.y - s + k, q.z - k));
}

/* The radius of a sphere centred at the object-space origin that contains the
 * whole shape (INFINITY for the unbounded plane). The distance to that sphere
 * is a lower bound of the shape's distance, and it is cheap. */
static inline real enclosing_radius(shape_kind kind, const shape_params *a)
{
    switch (kind) {
    case KIND_PLANE: return INFINITY;
    case KIND_SPHERE: return a->sphere.radius;
    case KIND_BOX: return v3_length(a->box.extents); /* the corners */
    case KIND_TORUS: return a->torus.r1 + a->torus.r2;  /* the outer equator */
    case KIND_CONE: /* the farther of the two rims */
        return real_max(sqrt(a->cone.r1 * a->cone.r1 + a->cone.h * a->cone.h),
                        sqrt(a->cone.r2 * a->cone.r2 + a->cone.h * a->cone.h));
    default: return a->octahedron.s; /* the vertices */
    }
}

/* Analytic normals: the normalised gradient of each sd_*, in object space.
 * Where the gradient is undefined (an axis, a centre) any unit vector is as
 * good as another; these pick one instead of dividing by zero. */

static inline real sign_of(real x) { return x < 0 ? -1 : 1; }

static inline vec3 normal_sphere(vec3 p)
{
    return v3_length2(p) > 0 ? v3_normalize(p) : v3(0, 1, 0);
}

static inline vec3 normal_box(vec3 p, vec3 extents)
{
    vec3 q = v3_sub(v3_abs(p), extents);
    vec3 sign = v3(sign_of(p.x), sign_of(p.y), sign_of(p.z));
    if (v3_max_component(q) > 0) /* outside: from the nearest point of the box */
        return v3_normalize(v3_mul(v3_max(q, 0), sign));
    if (q.x >= q.y && q.x >= q.z) return v3(sign.x, 0, 0); /* inside: nearest face */
    if (q.y >= q.z) return v3(0, sign.y, 0);
    return v3(0, 0, sign.z);
}

static inline vec3 normal_torus(vec3 p, real r1)
{
    real len_xz = sqrt(p.x * p.x + p.z * p.z);
    if (!(len_xz > 0)) return v3(0, sign_of(p.y), 0); /* on the axis */
    real radial = (len_xz - r1) / len_xz;
    vec3 g = v3(p.x * radial, p.y, p.z * radial);
    return v3_length2(g) > 0 ? v3_normalize(g) : v3(0, 1, 0);
}

static inline vec3 normal_cone(vec3 p, real r1, real r2, real h)
{
    /* the gradient of the 2D distance in (radius, height), lifted to 3D */
    real qx = sqrt(p.x * p.x + p.z * p.z), qy = p.y;
    real k2x = r2 - r1, k2y = 2 * h;
    real cax = qx - real_min(qx, qy < 0 ? r1 : r2), cay = fabs(qy) - h;
    real u = real_clamp(((r2 - qx) * k2x + (h - qy) * k2y) / (k2x * k2x + k2y * k2y), 0, 1);
    real cbx = qx - r2 + k2x * u, cby = qy - h + k2y * u;
    real sign = (cbx < 0 && cay < 0) ? -1 : 1;
    real gx = cax, gy = cay * sign_of(qy); /* the cap's vector, in (qx, qy) */
    if (cbx * cbx + cby * cby < cax * cax + cay * cay) gx = cbx, gy = cby;
    real len = sqrt(gx * gx + gy * gy);
    if (!(len > 0)) return v3(0, sign_of(qy), 0);
    gx *= sign / len, gy *= sign / len;
    if (!(qx > 0)) return v3(0, sign_of(gy), 0); /* on the axis */
    return v3(gx * p.x / qx, gy, gx * p.z / qx);
}

static inline vec3 normal_octahedron(vec3 p, real s)
{
    vec3 a = v3_abs(p), sign = v3(sign_of(p.x), sign_of(p.y), sign_of(p.z)), n;
    real m = a.x + a.y + a.z - s;
    vec3 q;
    int axis;
    if (3 * a.x < m)
        q = a, axis = 0;
    else if (3 * a.y < m)
        q = v3(a.y, a.z, a.x), axis = 1;
    else if (3 * a.z < m)
        q = v3(a.z, a.x, a.y), axis = 2;
    else /* nearest to the face itself */
        return v3_normalize(sign);
    real k = real_clamp((real)0.5 * (q.z - q.y + s), 0, s);
    vec3 v = v3(q.x, q.y - s + k, q.z - k); /* from the nearest edge point, permuted */
    if (!(v3_length2(v) > 0)) return v3_normalize(sign);
    v = v3_normalize(v);
    n = axis == 0 ? v : axis == 1 ? v3(v.z, v.x, v.y) : v3(v.y, v.z, v.x);
    return v3_mul(n, sign);
}

/* The exact distance of a shape of kind `kind` at object-space point p. */
static inline real shape_distance(shape_kind kind, const shape *sh, vec3 p)
{
    const shape_params *a = &sh->params;
    switch (kind) {
    case KIND_PLANE: return sd_plane(p, a->plane.normal, a->plane.displacement);
    case KIND_SPHERE: return sd_sphere(p, a->sphere.radius);
    case KIND_BOX: return sd_box(p, a->box.extents);
    case KIND_TORUS: return sd_torus(p, a->torus.r1, a->torus.r2);
    case KIND_CONE: return sd_cone(p, a->cone.r1, a->cone.r2, a->cone.h);
    default: return sd_octahedron(p, a->octahedron.s);
    }
}

/* The unit normal of a shape at object-space point p near its surface. */
static inline vec3 shape_normal(shape_kind kind, const shape *sh, vec3 p)
{
    const shape_params *a = &sh->params;
    switch (kind) {
    case KIND_PLANE: return a->plane.normal;
    case KIND_SPHERE: return normal_sphere(p);
    case KIND_BOX: return normal_box(p, a->box.extents);
    case KIND_TORUS: return normal_torus(p, a->torus.r1);
    case KIND_CONE: return normal_cone(p, a->cone.r1, a->cone.r2, a->cone.h);
    default: return normal_octahedron(p, a->octahedron.s);
    }
}

#endif
