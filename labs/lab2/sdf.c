/* sdf.c: the six exact distance functions and, for each kind, the
 * world-space wrapper that the shape's function pointer calls. */
#include "sdf.h"

real sd_plane(vec3 p, vec3 normal, real displacement)
{
    FLOPS(ADD, 1);
    return v3_dot(normal, p) - displacement;
}

real sd_sphere(vec3 p, real radius)
{
    FLOPS(ADD, 1);
    return v3_length(p) - radius;
}

real sd_box(vec3 p, vec3 extents)
{
    vec3 q = v3_sub(v3_abs(p), extents);
    real outside = v3_length(v3_max(q, 0)); /* distance from the box when outside */
    real inside = real_min(v3_max_component(q), 0); /* minus depth when inside */
    FLOPS(CMP, 1);
    FLOPS(ADD, 1);
    return outside + inside;
}

real sd_torus(vec3 p, real r1, real r2)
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

real sd_cone(vec3 p, real r1, real r2, real h)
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

real sd_octahedron(vec3 p, real s)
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

/* World-space wrappers: every call pays a full 4x4 transform. */

static real plane_distance(const shape *s, vec3 p)
{
    return sd_plane(p, s->params.plane.normal, s->params.plane.displacement);
}

static real sphere_distance(const shape *s, vec3 p)
{
    return sd_sphere(mat4_apply_point(&s->world_to_object, p), s->params.sphere.radius);
}

static real box_distance(const shape *s, vec3 p)
{
    return sd_box(mat4_apply_point(&s->world_to_object, p), s->params.box.extents);
}

static real torus_distance(const shape *s, vec3 p)
{
    return sd_torus(mat4_apply_point(&s->world_to_object, p), s->params.torus.r1,
                    s->params.torus.r2);
}

static real cone_distance(const shape *s, vec3 p)
{
    return sd_cone(mat4_apply_point(&s->world_to_object, p), s->params.cone.r1,
                   s->params.cone.r2, s->params.cone.h);
}

static real octahedron_distance(const shape *s, vec3 p)
{
    return sd_octahedron(mat4_apply_point(&s->world_to_object, p), s->params.octahedron.s);
}

// TODO(lab2): move the distance functions into sdf.h as static inline functions, called
// TODO(lab2): per kind by name rather than through this table.
const distance_fn distance_of_kind[KIND_COUNT] = {
    [KIND_PLANE] = plane_distance,   [KIND_SPHERE] = sphere_distance,
    [KIND_BOX] = box_distance,       [KIND_TORUS] = torus_distance,
    [KIND_CONE] = cone_distance,     [KIND_OCTAHEDRON] = octahedron_distance,
};
