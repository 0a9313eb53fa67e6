/* shade.h: normals and Phong shading with soft shadows and fog. */
#ifndef SHADE_H
#define SHADE_H

#include "march.h"

/* The unit direction from p towards a light; its distance in *dist, squared in *dist2. */
static inline vec3 toward_light(const light_desc *light, vec3 p, real *dist, real *dist2)
{
    vec3 to_light = v3_sub(light->position, p);
    *dist2 = v3_length2(to_light);
    *dist = sqrt(*dist2);
    FLOPS(SQRT, 1);
    FLOPS(DIV, 1);
    return v3_scale(to_light, 1 / *dist);
}

/* Outgoing radiance towards the camera from the hit h of ray r; shadow[i] is the soft
 * shadow of light i at the hit, read only where the light is above the surface. */
vec3 shade(const scene *s, ray r, hit h, vec3 normal, const float *shadow);

#endif
