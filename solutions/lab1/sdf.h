/* sdf.h: distance functions.
 *
 * Invariant of the sd_* family: each returns the EXACT signed Euclidean
 * distance from a point p in the shape's object space to its surface:
 * negative inside, zero on the surface, positive outside, and never changing
 * faster than the point moves (|d(p) - d(q)| <= |p - q|). The formulas are
 * Inigo Quilez's exact ones. Object space: centred at the origin, unrotated;
 * the torus ring and the cone axis follow y. One caveat: inside a spindle
 * torus (r1 < r2, where the tube overlaps itself) sd_torus is only a bound
 * (never too far, sometimes too near), which sphere tracing tolerates. */
#ifndef SDF_H
#define SDF_H

#include "scene.h"

real sd_plane(vec3 p, vec3 normal, real displacement); /* exact: a half-space */
real sd_sphere(vec3 p, real radius);                    /* exact */
real sd_box(vec3 p, vec3 extents);                      /* exact */
real sd_torus(vec3 p, real r1, real r2); /* exact for r1 >= r2; ring in the xz-plane */
real sd_cone(vec3 p, real r1, real r2, real h);         /* exact; capped, y in [-h, h] */
real sd_octahedron(vec3 p, real s);                     /* exact */

/* The distance_fn of each kind: world -> object transform, then sd_*. */
extern const distance_fn distance_of_kind[KIND_COUNT];

#endif
