/* scene.h: shapes grouped by kind, and per kind blocks of eight shapes as a
 * structure of arrays, from which the vector march loads eight at a time. */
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

// TODO(lab7): blocks of eight shapes of a kind pay padding that a tile's few shapes
// TODO(lab7): cannot fill: with rays in the lanes, the shapes need no blocks
/* Eight shapes of one kind as a structure of arrays, for the vector march:
 * field f of lane j is f[j], so one aligned load fills a register with eight
 * shapes. A kind's last block is padded with shapes that can never be the
 * nearest (bound -INFINITY), so no loop needs a scalar tail. */
typedef struct {
    float rotation[9][LANES]; /* world_to_object, row-major */
    float position[3][LANES]; /* world space */
    float bound[LANES];       /* enclosing radius (INFINITY for planes, -INFINITY padding) */
    float param[4][LANES];    /* the kind's params in shape_params order */
    int order[LANES];         /* kind << 24 | index in of_kind: the search order of ties */
} shape_block;

/* One kind's shapes in blocks of eight. Neighbours share a block (scene.c), so
 * that a ray far from a part of the scene skips its blocks whole. */
typedef struct {
    int blocks;         /* of_kind[kind].count / LANES, rounded up */
    shape_block *block; /* one aligned allocation */
} shape_lanes;

struct scene {
    shape_list of_kind[KIND_COUNT]; /* all shapes of one kind, in file order */
    shape_lanes lanes[KIND_COUNT];  /* the same shapes in blocks, for the vector march */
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
