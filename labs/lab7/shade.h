/* shade.h: normals and Phong shading with soft shadows and fog. */
#ifndef SHADE_H
#define SHADE_H

#include "march.h"

/* Outgoing radiance towards the camera from the hit h of ray r; shadow_rays is
 * scratch space for the shadow rays. */
vec3 shade(const scene *s, object_rays *shadow_rays, ray r, hit h, vec3 normal);

#endif
