/* march.h: sphere tracing of eight rays at once, over the shapes they can reach. */
#ifndef MARCH_H
#define MARCH_H

#include "cull.h"

typedef struct {
    int id;    /* index of the object hit, -1 for a miss */
    real t;    /* ray parameter of the hit, world units */
    int steps; /* steps taken */
} hit;

/* Eight rays in world space, one per lane: lane j is origin + t * dir (dir of unit
 * length) for t in [t_min[j], t_max[j]). Lanes without a ray hold finite values. */
typedef struct {
    _Alignas(32) float origin[3][LANES]; /* every field a whole aligned vector */
    float dir[3][LANES];
    float t_min[LANES], t_max[LANES];
    int lanes; /* bit j set: lane j holds a ray */
} ray8;

/* The eight rays of a packet in the space of one shape, lane j the ray of lane j: stage
 * 6's ray_block with its lanes turned from shapes to rays. Each ray passes the shape's
 * centre closest at t = closest_t; gap2 is the squared distance there less R^2. */
typedef struct {
    float origin[3][LANES], dir[3][LANES];
    float closest_t[LANES], gap2[LANES];
} shape_rays;

/* A packet of rays marched over the shapes of their tile. */
typedef struct {
    const tile_shapes *tile;
    const ray8 *r;
    shape_rays *rays; /* rays[u] in the space of tile->shape[u], made when first needed */
    unsigned *made;   /* made[u] == serial once rays[u] is this packet's */
    unsigned serial;
    _Alignas(32) float done[LANES]; /* beyond it no shape is within reach of the ray */
} packet;

int packet_init(packet *pk, const scene *s); /* 0, or -1 out of memory */
void packet_free(packet *pk);

/* Starts a packet of the rays r over the tile's shapes, rc their reach: finds where each
 * ray leaves the reach of the last shape that can stop it (or darken it). */
void packet_prepare(packet *pk, const tile_shapes *tile, const ray8 *r, reach rc);

/* Marches each ray of the packet from t_min until a distance <= HIT_THRESHOLD(t) (a
 * hit), t >= t_max or MAX_STEPS steps (misses), as stage 6 does, with the same nearest
 * distance at every step; and stops, a miss, where it is done. */
void march_primary(packet *pk, hit out[LANES]);

/* Quilez's soft shadow along each ray of the packet towards a light at t_max, marched in
 * the same way: 0 when blocked, up to 1 when the light is in full view. */
void march_shadow(packet *pk, float out[LANES]);

#endif
