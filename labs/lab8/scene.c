/* scene.c: scene_desc -> one array of shapes per kind. */
#include <stdlib.h>

#include "normal_fd.h"
#include "sdf.h"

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
    for (int k = 0; k < KIND_COUNT; k++) free(s->of_kind[k].items);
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
