/* stage.h: what every stage of the ladder provides to the shared driver,
 * the tests and the tools. Each stage defines `struct scene` its own way;
 * these functions are its only contract. Points are in world space and
 * object indices are positions in the scene file's "objects" array. */
#ifndef STAGE_H
#define STAGE_H

#include "camera.h"
#include "image.h"
#include "scene_desc.h"

typedef struct scene scene;

/* Builds the stage's representation of a validated scene; NULL if out of memory. */
scene *scene_build(const scene_desc *d);
void scene_free(scene *s);

/* Renders every pixel of fb (colour and all AOVs). */
void render(const scene *s, const camera *cam, framebuffer *fb);

/* The exact signed distance from p to the nearest object, and that object's
 * index in *nearest (-1 when the scene is empty). Ties between objects of one
 * kind go to the lower index; between kinds, stage 1 picks the lower index and
 * the stages that group shapes by kind the kind that comes first in shape_kind. */
real scene_distance(const scene *s, vec3 p, int *nearest);

/* The exact signed distance from p to object `index` alone. */
real scene_object_distance(const scene *s, int index, vec3 p);

/* The unit outward normal of object `index` at a point p near its surface,
 * reached at distance t along a ray: t is the scale of p, as in the hit
 * threshold HIT_EPS * t, and sets the step of a numerical estimate (stage 1). */
vec3 scene_normal(const scene *s, int index, vec3 p, real t);

#endif
