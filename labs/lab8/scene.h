/* scene.h: shapes grouped by kind, in the order of the nearest-shape search. */
#ifndef SCENE_H
#define SCENE_H

#include "mat.h"
#include "stage.h"

#ifdef REAL_DOUBLE
#error "stage 7 vectorises single precision: build it without PRECISION=double"
#endif

typedef struct {
    mat3 world_to_object; /* R^T: p_object = R^T * (p_world - position) */
    vec3 position;        /* world space */
    shape_params params;  /* object space */
    real bound_radius;    /* radius of a sphere about `position` that encloses the shape */
    int id;               /* index in the scene file */
} shape;

typedef struct {
    shape *items;
    int count;
} shape_list;

#define LANES 8 /* floats in one AVX2 register: the rays of one packet */

struct scene {
    shape_list of_kind[KIND_COUNT]; /* all shapes of one kind, in file order */
    const object_desc *objects;     /* by file index: kind and material for shading */
    int *slot;                      /* by file index: position in of_kind[kind] */
    int object_count;
    const light_desc *lights;
    int light_count;
};

static inline vec3 to_object(const shape *sh, vec3 p_world)
{
    return mat3_apply(&sh->world_to_object, v3_sub(p_world, sh->position));
}

#endif
