/* scene.h: shapes grouped by kind, and per kind a structure of arrays from
 * which the vector march loads eight shapes at a time. */
#ifndef SCENE_H
#define SCENE_H

#include "mat.h"
#include "stage.h"

#ifdef REAL_DOUBLE
#error "stage 6 vectorises single precision: build it without PRECISION=double"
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

#define LANES 8 /* floats in one AVX2 register */

/* One kind's shapes as a structure of arrays, for the vector march: field f of
 * shape i is f[i], so eight neighbouring shapes load into one register. The
 * arrays are padded to a multiple of LANES with shapes that can never be the
 * nearest (their bound is -INFINITY), so no loop needs a scalar tail. */
typedef struct {
    int count;          /* real shapes */
    int padded;         /* count rounded up to a multiple of LANES */
    float *rotation[9]; /* world_to_object, row-major */
    float *position[3]; /* world space */
    float *bound;       /* enclosing radius (INFINITY for planes, -INFINITY padding) */
    float *param[4];    /* the kind's params in shape_params order */
    int *id;            /* index in the scene file */
    float *storage;     /* the one aligned allocation behind the arrays */
} shape_lanes;

struct scene {
    shape_list of_kind[KIND_COUNT]; /* all shapes of one kind, in file order */
    shape_lanes lanes[KIND_COUNT];  /* the same shapes for the vector march */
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
