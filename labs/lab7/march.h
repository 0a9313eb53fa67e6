/* march.h: sphere tracing of primary and shadow rays. */
#ifndef MARCH_H
#define MARCH_H

#include "scene.h"

typedef struct {
    int id;    /* index of the object hit, -1 for a miss */
    real t;    /* ray parameter of the hit, world units */
    int steps; /* steps taken */
} hit;

// TODO(lab7): lanes become rays: eight rays in the space of one shape, as a ray_block
// TODO(lab7): turned round, made for the shapes a tile's list holds, not for all
/* One ray in the object spaces of the eight shapes of one shape_block: lane j
 * is the ray in the space of that block's shape j. It passes the shape's centre
 * closest at t = closest_t, so the squared distance from the centre at t is
 * closest_dist2 + (t - closest_t)^2, a sum of squares without cancellation.
 * The early termination needs that less bound^2, kept here as gap2, and the
 * bound twice, kept beside it so that the test loads from one place. */
typedef struct {
    float closest_t[LANES];
    float gap2[LANES];   /* closest_dist2 - bound * |bound|: -INF planes, +INF padding */
    float bound2[LANES]; /* 2 * bound: its sign bit marks the padding lanes */
    float origin[3][LANES], dir[3][LANES];
} ray_block;

/* One ray seen from every shape, block by block as in scene.lanes. A point at t
 * is origin + t * dir, with no matrix in the loop: rotation and translation
 * preserve t. */
typedef struct {
    ray_block *of_kind[KIND_COUNT];
} object_rays;

int object_rays_init(object_rays *rays, const scene *s); /* 0, or -1 out of memory */
void object_rays_free(object_rays *rays);

/* Transform a world-space ray origin / direction into every shape's space:
 * one matrix-vector product per shape, once per ray instead of once per step.
 * Set the origin first: set_dir also finds the closest approach. */
void object_rays_set_origin(object_rays *rays, const scene *s, vec3 origin);
void object_rays_set_dir(object_rays *rays, const scene *s, vec3 dir);

/* Marches the ray in `rays` from t = 0 until a distance <= HIT_EPS * t (a hit), t >= MAX_DISTANCE
 * or MAX_STEPS steps (both misses). */
hit march_primary(const scene *s, const object_rays *rays);

/* Quilez's soft shadow towards a light at distance light_dist along unit wi:
 * 0 when blocked, up to 1 when the light is in full view. `rays` is scratch space
 * for the shadow ray. */
real march_shadow(const scene *s, object_rays *rays, vec3 p, vec3 wi, real light_dist);

#endif
