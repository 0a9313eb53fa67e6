/* sdf.c: the six exact distance functions and, for each kind, the
 * world-space wrapper that the shape's function pointer calls.
 * Lab 1: write them. sdf.h states what each must return; tests/test_distance.c
 * checks them against independent ground truths (make unit-lab1). */
#include "sdf.h"

real sd_plane(vec3 p, vec3 normal, real displacement)
{
    // TODO(lab1): the signed distance to the plane dot(normal, x) = displacement
    // (normal has unit length); positive on the side the normal points to.
    (void)p, (void)normal, (void)displacement;
    return INFINITY;
}

real sd_sphere(vec3 p, real radius)
{
    // TODO(lab1): a sphere of `radius` centred at the origin.
    (void)p, (void)radius;
    return INFINITY;
}

real sd_box(vec3 p, vec3 extents)
{
    // TODO(lab1): a box with half-extents `extents`. Outside, the distance to the
    // nearest point of the box; inside, minus the distance to the nearest face.
    // Hint: q = |p| - extents per component tells which faces p is beyond.
    (void)p, (void)extents;
    return INFINITY;
}

real sd_torus(vec3 p, real r1, real r2)
{
    // TODO(lab1): a ring of radius r1 in the xz-plane, tube radius r2. Hint: in
    // the half-plane through the y axis and p the ring is a circle of radius r2.
    (void)p, (void)r1, (void)r2;
    return INFINITY;
}

real sd_cone(vec3 p, real r1, real r2, real h)
{
    // TODO(lab1): the capped cone along y from -h (radius r1) to +h (radius r2).
    // Hint: it is a solid of revolution, so work in 2D with (length(p.xz), p.y):
    // the distance to a trapezoid, the nearer of a cap and the slanted side.
    (void)p, (void)r1, (void)r2, (void)h;
    return INFINITY;
}

real sd_octahedron(vec3 p, real s)
{
    // TODO(lab1): the octahedron |x| + |y| + |z| = s. Exact, not the bound
    // (|x|+|y|+|z|-s)/sqrt(3): near edges and vertices the nearest point is on
    // an edge, not in a face plane. Hint: by symmetry, p = |p| is enough.
    (void)p, (void)s;
    return INFINITY;
}

/* World-space wrappers: every call pays a full 4x4 transform. */

static real plane_distance(const shape *s, vec3 p)
{
    return sd_plane(p, s->params.plane.normal, s->params.plane.displacement);
}

static real sphere_distance(const shape *s, vec3 p)
{
    // TODO(lab1): the distance functions work in object space: bring p there
    // with s->world_to_object (see mat.h), then call sd_sphere.
    return sd_sphere(p, s->params.sphere.radius);
}

static real box_distance(const shape *s, vec3 p)
{
    // TODO(lab1): the distance functions work in object space: bring p there
    // with s->world_to_object (see mat.h), then call sd_box.
    return sd_box(p, s->params.box.extents);
}

static real torus_distance(const shape *s, vec3 p)
{
    // TODO(lab1): the distance functions work in object space: bring p there
    // with s->world_to_object (see mat.h), then call sd_torus.
    return sd_torus(p, s->params.torus.r1,
                    s->params.torus.r2);
}

static real cone_distance(const shape *s, vec3 p)
{
    // TODO(lab1): the distance functions work in object space: bring p there
    // with s->world_to_object (see mat.h), then call sd_cone.
    return sd_cone(p, s->params.cone.r1,
                   s->params.cone.r2, s->params.cone.h);
}

static real octahedron_distance(const shape *s, vec3 p)
{
    // TODO(lab1): the distance functions work in object space: bring p there
    // with s->world_to_object (see mat.h), then call sd_octahedron.
    return sd_octahedron(p, s->params.octahedron.s);
}

const distance_fn distance_of_kind[KIND_COUNT] = {
    [KIND_PLANE] = plane_distance,   [KIND_SPHERE] = sphere_distance,
    [KIND_BOX] = box_distance,       [KIND_TORUS] = torus_distance,
    [KIND_CONE] = cone_distance,     [KIND_OCTAHEDRON] = octahedron_distance,
};
