/* march.h: sphere tracing of primary and shadow rays. */
#ifndef MARCH_H
#define MARCH_H

#include "scene.h"

typedef struct {
    int id;    /* index of the object hit, -1 for a miss */
    real t;    /* ray parameter of the hit, world units */
    int steps; /* steps taken */
} hit;

/* Marches r from t = 0 until a distance <= HIT_EPS * t (a hit), t >= MAX_DISTANCE
 * or MAX_STEPS steps (both misses). */
hit march_primary(const scene *s, ray r);

/* Quilez's soft shadow towards a light at distance light_dist along unit wi:
 * 0 when blocked, up to 1 when the light is in full view. */
real march_shadow(const scene *s, vec3 p, vec3 wi, real light_dist);

#endif
