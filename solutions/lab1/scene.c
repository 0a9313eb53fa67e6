/* scene.c: scene_desc -> array of generic shapes. */
#include <stdlib.h>

#include "sdf.h"

scene *scene_build(const scene_desc *d)
{
    scene *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->shapes = calloc((size_t)(d->object_count ? d->object_count : 1), sizeof *s->shapes);
    if (!s->shapes) {
        free(s);
        return NULL;
    }
    s->shape_count = d->object_count;
    for (int i = 0; i < d->object_count; i++) {
        const object_desc *o = &d->objects[i];
        s->shapes[i] = (shape){distance_of_kind[o->kind],
                               mat4_world_to_object(o->position, o->rotation), o->p, o->mat};
    }
    s->lights = d->lights;
    s->light_count = d->light_count;
    return s;
}

void scene_free(scene *s)
{
    if (!s) return;
    free(s->shapes);
    free(s);
}

real scene_object_distance(const scene *s, int index, vec3 p)
{
    const shape *sh = &s->shapes[index];
    WORK(WORK_EXACT, 1);
    return sh->distance(sh, p);
}

real scene_distance(const scene *s, vec3 p, int *nearest)
{
    real best = INFINITY;
    int best_index = -1;
    for (int i = 0; i < s->shape_count; i++) {
        real d = scene_object_distance(s, i, p);
        FLOPS(CMP, 1);
        if (d < best) {
            best = d;
            best_index = i;
        }
    }
    *nearest = best_index;
    return best;
}
