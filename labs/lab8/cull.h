/* cull.h: the shapes that the rays of a tile of pixels can need.
 *
 * A tile's rays lie in a cone about an axis. Cut the cone into slices along t: at any
 * point of slice i the nearest distance is at most U_i (every slice is near something,
 * an upper bound is cheap), so a shape farther than U_i from all of slice i is never
 * the nearest there and its slice list leaves it out. The lists are exact: a step
 * searches its slice's list and finds the nearest distance that searching every shape
 * would find. And a ray is done where it leaves the reach of the last shape that can
 * stop it (the hit threshold) or darken it (for a shadow ray, t / SHADOW_K). */
#ifndef CULL_H
#define CULL_H

#include "camera.h"
#include "params.h"
#include "scene.h"

#ifndef TILE
#define TILE 16 /* pixels on a side of a tile */
#endif
#ifndef SLICE
#define SLICE 0.5f /* length in t of a slice of a tile's rays, world units */
#endif
#define MAX_SLICES 512 /* more would be longer slices */

typedef struct {
    real a, b; /* reach(t) = a + b t, world units */
} reach;

/* HIT_THRESHOLD(t) of params.h, written as a + b t (relative: a = 0; absolute: b = 0). */
static inline reach hit_reach(void)
{
    return (reach){HIT_THRESHOLD((real)0), HIT_THRESHOLD((real)1) - HIT_THRESHOLD((real)0)};
}

/* A shadow ray is blocked at the hit threshold and darkened below t / SHADOW_K. */
static inline reach shadow_reach(void)
{
    reach r = hit_reach();
    r.b = real_max(r.b, 1 / (real)SHADOW_K);
    return r;
}

/* The rays of a tile: the point at t of each lies within r0 + t * spread of the point
 * apex + t * axis, for t in [0, length). */
typedef struct {
    vec3 apex, axis; /* axis: unit length */
    real r0, spread, length;
} ray_cone;

/* The primary rays through the pixel centres of [x0, x1) x [y0, y1). */
ray_cone primary_cone(const camera *cam, int x0, int y0, int x1, int y1);

/* Shadow rays from points within `radius` of `centre` towards a light at `light`. */
ray_cone shadow_cone(vec3 centre, real radius, vec3 light);

/* What a tile's rays can need, as positions in shape[], its shapes in search order (by
 * kind, then file index): at t in slice i, [i slice, (i + 1) slice), the nearest shape
 * is one of index[first[i * KIND_COUNT]] to index[first[(i + 1) * KIND_COUNT] - 1],
 * those of kind k from first[i * KIND_COUNT + k] on; and reach[0 .. reaches - 1] are
 * the shapes that can come within reach of a ray. */
typedef struct {
    const shape **shape;
    int count;
    int *reach, reaches;
    real slice;
    int slices;
    int *first;   /* slices * KIND_COUNT + 1 entries */
    int *index;   /* the slices' lists, one after the other */
    float *upper; /* per slice: U_i, an upper bound of the nearest distance in it */
    /* (the per-slice arrays are 32-byte aligned and hold MAX_SLICES entries) */
    /* scratch */
    int total;            /* shapes in the scene */
    int *key, *pos, room; /* the entries before sorting: slice * KIND_COUNT + kind, position */
    const shape **all;    /* every shape of the scene, in search order */
    shape_kind *kind;     /* and its kind */
    float *centre;        /* its distance at its own centre */
    float *along, *off;   /* its centre's place about the cone's axis */
    unsigned char *near;  /* whether it can come within reach */
    int *best;            /* per slice: the shape that gave U_i so far */
    float *mid, *radius;  /* per slice: its ball, about apex + mid * axis */
} tile_shapes;

int tile_shapes_init(tile_shapes *t, const scene *s); /* 0, or -1 out of memory */
void tile_shapes_free(tile_shapes *t);

/* The shapes that the rays of cone c can need, rc their reach. 0, or -1 out of memory. */
int cull(const scene *s, const ray_cone *c, reach rc, tile_shapes *out);

#endif
