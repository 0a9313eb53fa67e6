/* scene.h: the scene as an array of generic shapes.
 * Each shape carries a pointer to its kind's distance function, as an
 * object-oriented design would; the compiler cannot inline through it. */
#ifndef SCENE_H
#define SCENE_H

#include "mat.h"
#include "stage.h"

typedef struct shape shape;

/* The exact signed distance from a world-space point to the shape. */
typedef real (*distance_fn)(const shape *s, vec3 p_world);

// TODO(lab2): a generic shape calls its distance through a pointer, which the compiler
// TODO(lab2): cannot inline. Group the shapes by kind, one typed array per kind, and keep
// TODO(lab2): a 3x3 rotation plus a translation instead of the 4x4 matrix.
struct shape {
    distance_fn distance;
    mat4 world_to_object; /* p_object = world_to_object * p_world */
    shape_params params;  /* object space */
    material mat;
};

struct scene {
    shape *shapes;
    int shape_count;
    const light_desc *lights;
    int light_count;
};

#endif
