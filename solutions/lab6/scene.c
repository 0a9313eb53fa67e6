/* scene.c: scene_desc -> one array of shapes per kind. */
#include <stdlib.h>

#include "normal_fd.h"
#include "sdf.h"

/* The parameters of a kind, flattened in shape_params order (at most four). */
static int params_of(shape_kind kind, const shape_params *a, float out[4])
{
    switch (kind) {
    case KIND_PLANE:
        out[0] = a->plane.normal.x, out[1] = a->plane.normal.y, out[2] = a->plane.normal.z;
        out[3] = a->plane.displacement;
        return 4;
    case KIND_SPHERE: out[0] = a->sphere.radius; return 1;
    case KIND_BOX:
        out[0] = a->box.extents.x, out[1] = a->box.extents.y, out[2] = a->box.extents.z;
        return 3;
    case KIND_TORUS: out[0] = a->torus.r1, out[1] = a->torus.r2; return 2;
    case KIND_CONE: out[0] = a->cone.r1, out[1] = a->cone.r2, out[2] = a->cone.h; return 3;
    default: out[0] = a->octahedron.s; return 1;
    }
}

/* Fills the structure of arrays of one kind from its shape list. */
static int lanes_build(shape_lanes *l, shape_kind kind, const shape_list *shapes)
{
    enum { FIELDS = 9 + 3 + 1 + 4 };
    l->count = shapes->count;
    l->padded = (shapes->count + LANES - 1) / LANES * LANES;
    size_t n = (size_t)(l->padded ? l->padded : LANES);
    l->storage = aligned_alloc(32, FIELDS * n * sizeof(float));
    l->id = calloc(n, sizeof(int));
    if (!l->storage || !l->id) return -1;
    for (int f = 0; f < 9; f++) l->rotation[f] = l->storage + f * n;
    for (int f = 0; f < 3; f++) l->position[f] = l->storage + (9 + f) * n;
    l->bound = l->storage + 12 * n;
    for (int f = 0; f < 4; f++) l->param[f] = l->storage + (13 + f) * n;
    for (size_t i = 0; i < n; i++) {
        int real_shape = (int)i < shapes->count;
        const shape *sh = &shapes->items[real_shape ? i : 0];
        float param[4] = {1, 1, 1, 1}; /* padding: any finite shape will do */
        if (real_shape) params_of(kind, &sh->params, param);
        for (int f = 0; f < 9; f++)
            l->rotation[f][i] = real_shape ? sh->world_to_object.m[f / 3][f % 3] : f % 4 == 0;
        l->position[0][i] = real_shape ? sh->position.x : 0;
        l->position[1][i] = real_shape ? sh->position.y : 0;
        l->position[2][i] = real_shape ? sh->position.z : 0;
        l->bound[i] = real_shape ? sh->bound_radius : -INFINITY;
        for (int f = 0; f < 4; f++) l->param[f][i] = param[f];
        l->id[i] = real_shape ? sh->id : -1;
    }
    return 0;
}

scene *scene_build(const scene_desc *d)
{
    scene *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    int count[KIND_COUNT] = {0};
    for (int i = 0; i < d->object_count; i++) count[d->objects[i].kind]++;
    s->slot = calloc((size_t)(d->object_count ? d->object_count : 1), sizeof(int));
    if (!s->slot) {
        free(s);
        return NULL;
    }
    for (int k = 0; k < KIND_COUNT; k++) {
        s->of_kind[k].items = calloc((size_t)(count[k] ? count[k] : 1), sizeof(shape));
        if (!s->of_kind[k].items) {
            scene_free(s);
            return NULL;
        }
    }
    for (int i = 0; i < d->object_count; i++) {
        const object_desc *o = &d->objects[i];
        shape_list *l = &s->of_kind[o->kind];
        s->slot[i] = l->count;
        /* a plane is given in world space: its position and rotation are unused */
        int plane = o->kind == KIND_PLANE;
        mat3 w2o = mat3_transpose(mat3_rotation_deg(plane ? v3(0, 0, 0) : o->rotation));
        l->items[l->count++] = (shape){w2o, plane ? v3(0, 0, 0) : o->position, o->p,
                                       enclosing_radius(o->kind, &o->p), i};
    }
    for (int k = 0; k < KIND_COUNT; k++) {
        if (lanes_build(&s->lanes[k], (shape_kind)k, &s->of_kind[k])) {
            scene_free(s);
            return NULL;
        }
    }
    s->objects = d->objects;
    s->object_count = d->object_count;
    s->lights = d->lights;
    s->light_count = d->light_count;
    return s;
}

void scene_free(scene *s)
{
    if (!s) return;
    free(s->slot);
    for (int k = 0; k < KIND_COUNT; k++) {
        free(s->of_kind[k].items);
        free(s->lanes[k].storage);
        free(s->lanes[k].id);
    }
    free(s);
}

/* The shape of file index `index`. */
static const shape *shape_of(const scene *s, int index)
{
    return &s->of_kind[s->objects[index].kind].items[s->slot[index]];
}

real scene_object_distance(const scene *s, int index, vec3 p)
{
    const shape *sh = shape_of(s, index);
    WORK(WORK_EXACT, 1);
    return shape_distance(s->objects[index].kind, sh, to_object(sh, p));
}

vec3 scene_normal(const scene *s, int index, vec3 p)
{
#if NORMALS_NUMERIC /* the accuracy study's knob: stage 1's normals */
    return normal_by_differences(s, index, p);
#endif
    const shape *sh = shape_of(s, index);
    WORK(WORK_NORMALS, 1);
    vec3 n = shape_normal(s->objects[index].kind, sh, to_object(sh, p));
    return mat3_apply_transposed(&sh->world_to_object, n); /* back to world space */
}
