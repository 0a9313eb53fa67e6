/* scene_fuzz.c: a libFuzzer target for the scene loader (common/scene_load.c).
 *
 * Each input is the bytes of a scene file, given to scene_parse(), the loader's entry point
 * from memory (scene_load() reads the file and calls it; the replay driver checks that both
 * agree). The loader promises one of two things, and this target checks both:
 *   - the scene is rejected: -1, an empty scene_desc, and one line "FILE: FIELD: problem"
 *     whose FIELD is a path that exists in the document up to its last step
 *     ("objects[3].params" exists when the message is about "objects[3].params.radius");
 *   - the scene is accepted: every value is finite and in its documented range, the stage
 *     this target is linked with builds it (scene_build), and a one-pixel render of it
 *     holds no NaN or Inf, a valid object id and a step count within MAX_STEPS.
 * A broken promise aborts with the reason on stderr, which libFuzzer reports as a crash.
 *
 * Built once per stage (the stage's sources are linked in; see mk/fuzz.mk). */
#include <cjson/cJSON.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "params.h"
#include "stage.h"

#define FUZZ_NAME "fuzz.json"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void broken(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("scene_fuzz: broken promise: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    abort();
}

/* ---- rejected scenes: the shape of the message ---- */

/* The names a field path may use, one step at a time. */
static const char *const FIELD_NAMES[] = {
    "camera", "fov", "position", "rotation", "pointlight", "emission", "objects", "kind",
    "reflection", "shininess", "color", "params", "normal", "displacement", "radius",
    "extents", "r1", "r2", "s", "x", "y", "z"};

static int known_name(const char *s, size_t n)
{
    for (size_t i = 0; i < sizeof FIELD_NAMES / sizeof *FIELD_NAMES; i++)
        if (strlen(FIELD_NAMES[i]) == n && memcmp(FIELD_NAMES[i], s, n) == 0) return 1;
    return 0;
}

/* Follows one step of a field path ("params", or "[3]") from j; NULL where it leads nowhere. */
static const cJSON *step(const cJSON *j, const char *name, size_t n, long index)
{
    if (!j) return NULL;
    if (index >= 0) return cJSON_IsArray(j) ? cJSON_GetArrayItem(j, (int)index) : NULL;
    char key[32];
    if (n >= sizeof key || !cJSON_IsObject(j)) return NULL;
    memcpy(key, name, n);
    key[n] = 0;
    return cJSON_GetObjectItemCaseSensitive(j, key);
}

/* Checks that `field` (n bytes) is a well-formed path of known names and indices, and that
 * every step but the last leads somewhere in the document (the last may be missing: that is
 * what some messages say). */
static void check_field_path(const char *field, size_t n, const cJSON *root, const char *err)
{
    const cJSON *at = root;
    size_t i = 0;
    int steps = 0;
    while (i < n) {
        const cJSON *parent = at;
        if (field[i] == '[') {
            size_t d = ++i;
            long index = 0;
            while (i < n && field[i] >= '0' && field[i] <= '9' && i - d < 9)
                index = index * 10 + (field[i++] - '0');
            if (i == d || i >= n || field[i] != ']')
                broken("malformed index in the field of \"%s\"", err);
            i++;
            at = step(parent, NULL, 0, index);
        } else {
            if (steps > 0) {
                if (field[i] != '.') broken("malformed field path in \"%s\"", err);
                i++;
            }
            size_t s = i;
            while (i < n && field[i] != '.' && field[i] != '[') i++;
            if (!known_name(field + s, i - s))
                broken("unknown name \"%.*s\" in the field of \"%s\"", (int)(i - s), field + s,
                       err);
            at = step(parent, field + s, i - s, -1);
        }
        steps++;
        if (i < n && !at)
            broken("the field of \"%s\" leads nowhere in the document at byte %zu of it", err,
                   i);
    }
}

static void check_rejection(const uint8_t *data, size_t size, const scene_desc *d,
                            const char *err)
{
    if (d->objects || d->lights || d->object_count || d->light_count)
        broken("the scene is not empty after an error (\"%s\")", err);
    size_t len = strlen(err);
    for (size_t i = 0; i < len; i++) {
        unsigned char ch = (unsigned char)err[i];
        if (ch < 0x20 || ch >= 0x7f)
            broken("the message holds byte 0x%02x at %zu, not one line of printable text: "
                   "\"%s\"", ch, i, err);
    }
    const char *prefix = FUZZ_NAME ": ";
    if (strncmp(err, prefix, strlen(prefix)) != 0)
        broken("the message does not start with the file name: \"%s\"", err);
    const char *field = err + strlen(prefix), *sep = strstr(field, ": ");
    if (!sep || sep == field || !sep[2]) broken("the message is not FILE: FIELD: problem: "
                                                "\"%s\"", err);
    size_t n = (size_t)(sep - field);
    if (n == 4 && memcmp(field, "JSON", 4) == 0) {
        /* the document itself is wrong: cJSON or the top level must say so */
        const char *end = NULL;
        cJSON *root = cJSON_ParseWithLengthOpts((const char *)data, size, &end, 0);
        int top_ok = root && cJSON_IsObject(root);
        if (top_ok) {
            while (end < (const char *)data + size && *end && strchr(" \t\n\r", *end)) end++;
            top_ok = end == (const char *)data + size;
        }
        cJSON_Delete(root);
        if (top_ok) broken("\"%s\" blames the JSON of a well-formed document", err);
        return;
    }
    cJSON *root = cJSON_ParseWithLength((const char *)data, size);
    if (!root) broken("\"%s\" names a field of a document that does not parse", err);
    check_field_path(field, n, root, err);
    cJSON_Delete(root);
}

/* ---- accepted scenes: values, build, one pixel ---- */

static int finite3(vec3 v)
{
    return real_is_finite(v.x) && real_is_finite(v.y) && real_is_finite(v.z);
}

static int nonneg3(vec3 v) { return v.x >= 0 && v.y >= 0 && v.z >= 0; }

static void check_values(const scene_desc *d)
{
    const camera_desc *c = &d->camera;
    if (!(real_is_finite(c->fov) && c->fov > 0 && c->fov < 180))
        broken("accepted camera.fov %g", (double)c->fov);
    if (!finite3(c->position) || !finite3(c->rotation)) broken("accepted a non-finite camera");
    if (d->light_count < 1 || !d->lights) broken("accepted %d lights", d->light_count);
    for (int i = 0; i < d->light_count; i++)
        if (!finite3(d->lights[i].position) || !finite3(d->lights[i].emission) ||
            !nonneg3(d->lights[i].emission))
            broken("accepted pointlight[%d] with a non-finite or negative value", i);
    if (d->object_count < 0 || (d->object_count > 0 && !d->objects))
        broken("accepted %d objects", d->object_count);
    for (int i = 0; i < d->object_count; i++) {
        const object_desc *o = &d->objects[i];
        const material *m = &o->mat;
        if ((unsigned)o->kind >= KIND_COUNT) broken("objects[%d]: kind %d", i, o->kind);
        if (!finite3(o->position) || !finite3(o->rotation) || !finite3(m->color) ||
            !nonneg3(m->color) || !(m->reflection >= 0 && m->reflection <= 1) ||
            !(real_is_finite(m->shininess) && m->shininess >= 0))
            broken("objects[%d]: accepted a non-finite or out-of-range value", i);
        const shape_params *p = &o->p;
        int ok = 1;
        switch (o->kind) {
        case KIND_PLANE: {
            double l = (double)p->plane.normal.x * p->plane.normal.x +
                       (double)p->plane.normal.y * p->plane.normal.y +
                       (double)p->plane.normal.z * p->plane.normal.z;
            ok = finite3(p->plane.normal) && l > 0.999 && l < 1.001 &&
                 real_is_finite(p->plane.displacement);
            break;
        }
        case KIND_SPHERE: ok = real_is_finite(p->sphere.radius) && p->sphere.radius > 0; break;
        case KIND_BOX: ok = finite3(p->box.extents) && nonneg3(p->box.extents); break;
        case KIND_TORUS:
            ok = real_is_finite(p->torus.r1) && real_is_finite(p->torus.r2) &&
                 p->torus.r1 >= 0 && p->torus.r2 > 0;
            break;
        case KIND_CONE:
            ok = real_is_finite(p->cone.r1) && real_is_finite(p->cone.r2) &&
                 real_is_finite(p->cone.h) && p->cone.r1 >= 0 && p->cone.r2 >= 0 &&
                 (p->cone.r1 > 0 || p->cone.r2 > 0) && p->cone.h > 0;
            break;
        case KIND_OCTAHEDRON: ok = real_is_finite(p->octahedron.s) && p->octahedron.s > 0; break;
        default: break;
        }
        if (!ok) broken("objects[%d]: accepted %s parameters out of range", i,
                        shape_kind_names[o->kind]);
    }
}

static void check_render(const scene_desc *d)
{
    scene *s = scene_build(d);
    if (!s) broken("scene_build failed on an accepted scene of %d objects", d->object_count);
    framebuffer fb;
    if (framebuffer_init(&fb, 1, 1)) broken("out of memory for one pixel");
    camera cam = camera_make(&d->camera, 1, 1);
    render(s, &cam, &fb);
    if (!finite3(fb.color[0]) || !real_is_finite(fb.depth[0]) || !finite3(fb.normal[0]))
        broken("the pixel is not finite: colour (%g, %g, %g), depth %g, normal (%g, %g, %g)",
               (double)fb.color[0].x, (double)fb.color[0].y, (double)fb.color[0].z,
               (double)fb.depth[0], (double)fb.normal[0].x, (double)fb.normal[0].y,
               (double)fb.normal[0].z);
    if (fb.id[0] < -1 || fb.id[0] >= d->object_count)
        broken("the pixel's object id %d is not -1 or an index of %d objects", fb.id[0],
               d->object_count);
    if (fb.steps[0] < 0 || fb.steps[0] > MAX_STEPS)
        broken("the pixel took %d steps, beyond MAX_STEPS", fb.steps[0]);
    framebuffer_free(&fb);
    scene_free(s);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    scene_desc d;
    char err[512];
    memset(&d, 0x5a, sizeof d); /* the loader must empty it whatever it held */
    memset(err, 0, sizeof err);
    int rc = scene_parse(FUZZ_NAME, (const char *)data, size, &d, err, sizeof err);
    if (rc == -1) {
        if (!memchr(err, 0, sizeof err - 1)) broken("the message fills the whole buffer");
        check_rejection(data, size, &d, err);
        return 0;
    }
    if (rc != 0) broken("scene_parse returned %d", rc);
    if (err[0]) broken("an accepted scene left a message: \"%s\"", err);
    check_values(&d);
    check_render(&d);
    scene_desc_free(&d);
    return 0;
}
