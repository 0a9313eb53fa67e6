/* scene.c: scene_desc -> one array of shapes per kind, and its blocks of eight. */
#include <stdint.h>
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

typedef struct {
    float key;
    int index;
} keyed;

static int keyed_compare(const void *a, const void *b)
{
    const keyed *x = a, *y = b;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return (x->index > y->index) - (x->index < y->index);
}

/* Orders the shapes so that each block of eight holds neighbours: sort the
 * centres along their widest axis, cut at a multiple of eight near the median,
 * and recurse into both sides. A block is skipped only when all eight of its
 * shapes are far from the ray, and a ray is near few places at a time. */
static void order_by_space(const shape *items, int *order, int n, keyed *scratch)
{
    if (n <= LANES) return;
    vec3 lo = items[order[0]].position, hi = lo;
    for (int i = 1; i < n; i++) {
        vec3 c = items[order[i]].position;
        lo = v3(real_min(lo.x, c.x), real_min(lo.y, c.y), real_min(lo.z, c.z));
        hi = v3(real_max(hi.x, c.x), real_max(hi.y, c.y), real_max(hi.z, c.z));
    }
    vec3 size = v3_sub(hi, lo);
    int axis = size.x >= size.y && size.x >= size.z ? 0 : size.y >= size.z ? 1 : 2;
    for (int i = 0; i < n; i++) {
        vec3 c = items[order[i]].position;
        scratch[i] = (keyed){axis == 0 ? c.x : axis == 1 ? c.y : c.z, order[i]};
    }
    qsort(scratch, (size_t)n, sizeof *scratch, keyed_compare);
    for (int i = 0; i < n; i++) order[i] = scratch[i].index;
    int left = (n / 2 + LANES - 1) / LANES * LANES;
    order_by_space(items, order, left, scratch);
    order_by_space(items, order + left, n - left, scratch);
}

/* Fills the blocks of one kind from its shape list, neighbours together. */
static int lanes_build(shape_lanes *l, shape_kind kind, const shape_list *shapes)
{
    l->blocks = (shapes->count + LANES - 1) / LANES;
    size_t n = (size_t)(l->blocks ? l->blocks : 1) * LANES;
    l->block = aligned_alloc(32, n / LANES * sizeof(shape_block));
    int *order = malloc(n * sizeof *order);
    keyed *scratch = malloc(n * sizeof *scratch);
    int ok = l->block && order && scratch;
    if (ok) {
        for (int i = 0; i < shapes->count; i++) order[i] = i;
#ifndef SHAPES_IN_FILE_ORDER /* a knob to measure what the order is worth */
        order_by_space(shapes->items, order, shapes->count, scratch);
#endif
    }
    for (size_t i = 0; ok && i < n; i++) {
        shape_block *b = &l->block[i / LANES];
        int j = (int)(i % LANES), real_shape = (int)i < shapes->count;
        int index = real_shape ? order[i] : 0;
        const shape *sh = &shapes->items[index];
        float param[4] = {1, 1, 1, 1}; /* padding: any finite shape will do */
        if (real_shape) params_of(kind, &sh->params, param);
        for (int f = 0; f < 9; f++)
            b->rotation[f][j] = real_shape ? sh->world_to_object.m[f / 3][f % 3] : f % 4 == 0;
        b->position[0][j] = real_shape ? sh->position.x : 0;
        b->position[1][j] = real_shape ? sh->position.y : 0;
        b->position[2][j] = real_shape ? sh->position.z : 0;
        b->bound[j] = real_shape ? sh->bound_radius : -INFINITY;
        for (int f = 0; f < 4; f++) b->param[f][j] = param[f];
        b->order[j] = real_shape ? (int)kind << 24 | index : INT32_MAX;
    }
    free(order);
    free(scratch);
    return ok ? 0 : -1;
}

scene *scene_build(const scene_desc *d)
{
    scene *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    int count[KIND_COUNT] = {0};
    for (int i = 0; i < d->object_count; i++) count[d->objects[i].kind]++;
    for (int k = 0; k < KIND_COUNT; k++)
        if (count[k] >= 1 << 24) { /* shape_block.order keeps 24 bits of index */
            free(s);
            return NULL;
        }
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
        free(s->lanes[k].block);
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

vec3 scene_normal(const scene *s, int index, vec3 p, real t)
{
#if NORMALS_NUMERIC /* the accuracy study's knob: stage 1's normals */
    return normal_by_differences(s, index, p, t);
#endif
    (void)t; /* the gradient itself needs no step */
    const shape *sh = shape_of(s, index);
    WORK(WORK_NORMALS, 1);
    vec3 n = shape_normal(s->objects[index].kind, sh, to_object(sh, p));
    return mat3_apply_transposed(&sh->world_to_object, n); /* back to world space */
}
