/* scene_load.c: the course's JSON scene format -> a validated scene_desc.
 *
 * Every field is checked before any stage sees it, so the renderer never
 * marches a NaN radius. Errors name the file and the field path
 * ("objects[3].params.radius: must be > 0"), one line, no partial scene. */
#include <cjson/cJSON.h>
#include <errno.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "scene_desc.h"

const char *const shape_kind_names[KIND_COUNT] = {
    "plane", "sphere", "box", "torus", "cone", "octahedron"};

enum { MAX_SCENE_BYTES = 64 << 20, MAX_OBJECTS = 1 << 20, MAX_LIGHTS = 1024 };

typedef struct {
    const char *file;
    char *err;
    size_t errlen;
} load_ctx;

/* Formats "FILE: FIELD: message" into the context's error buffer; returns -1. */
static int fail(load_ctx *c, const char *field, const char *fmt, ...)
{
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    snprintf(c->err, c->errlen, "%s: %s: %s", c->file, field, msg);
    return -1;
}

static const char *type_name(const cJSON *j)
{
    if (!j) return "missing";
    if (cJSON_IsNumber(j)) return "a number";
    if (cJSON_IsString(j)) return "a string";
    if (cJSON_IsBool(j)) return "a boolean";
    if (cJSON_IsNull(j)) return "null";
    if (cJSON_IsArray(j)) return "an array";
    return "an object";
}

/* Finite test on the bits of a double (survives -ffast-math, unlike isfinite). */
static int double_is_finite(double v)
{
    uint64_t b;
    memcpy(&b, &v, sizeof b);
    return ((b >> 52) & 0x7ff) != 0x7ff;
}

/* Reads a finite number field that must lie in [lo, hi] (lo_open: (lo, hi]). */
static int get_number(load_ctx *c, const cJSON *j, const char *field, double lo, int lo_open,
                      double hi, real *out)
{
    if (!cJSON_IsNumber(j))
        return fail(c, field, "expected a number, found %s", type_name(j));
    double v = j->valuedouble;
    real r = (real)v;
    if (!double_is_finite(v) || !real_is_finite(r))
        return fail(c, field, "must be a finite number");
    /* an open bound holds for the float too: 1e-300 is not a radius > 0 once rounded */
    if (lo_open ? !(v > lo && r > lo) : !(v >= lo))
        return fail(c, field, "must be %s %g, found %g", lo_open ? ">" : ">=", lo, v);
    if (!(v <= hi))
        return fail(c, field, "must be <= %g, found %g", hi, v);
    *out = r;
    return 0;
}

static int get_vec3(load_ctx *c, const cJSON *j, const char *field, double lo, vec3 *out)
{
    static const char *const axes[3] = {"x", "y", "z"};
    real v[3];
    char sub[160];
    if (!cJSON_IsObject(j))
        return fail(c, field, "expected an object {\"x\", \"y\", \"z\"}, found %s",
                    type_name(j));
    for (int i = 0; i < 3; i++) {
        snprintf(sub, sizeof sub, "%s.%s", field, axes[i]);
        if (get_number(c, cJSON_GetObjectItemCaseSensitive(j, axes[i]), sub, lo, 0, HUGE_VAL,
                       &v[i]))
            return -1;
    }
    *out = v3(v[0], v[1], v[2]);
    return 0;
}

#define FIELD(obj, name) cJSON_GetObjectItemCaseSensitive((obj), (name))

static int load_camera(load_ctx *c, const cJSON *j, camera_desc *cam)
{
    if (!cJSON_IsObject(j))
        return fail(c, "camera", "expected an object, found %s", type_name(j));
    if (get_number(c, FIELD(j, "fov"), "camera.fov", 0, 1, HUGE_VAL, &cam->fov)) return -1;
    if (!(cam->fov < 180)) return fail(c, "camera.fov", "must be < 180 degrees");
    if (get_vec3(c, FIELD(j, "position"), "camera.position", -HUGE_VAL, &cam->position))
        return -1;
    return get_vec3(c, FIELD(j, "rotation"), "camera.rotation", -HUGE_VAL, &cam->rotation);
}

static int load_light(load_ctx *c, const cJSON *j, const char *field, light_desc *l)
{
    char sub[96];
    if (!cJSON_IsObject(j))
        return fail(c, field, "expected an object, found %s", type_name(j));
    snprintf(sub, sizeof sub, "%s.position", field);
    if (get_vec3(c, FIELD(j, "position"), sub, -HUGE_VAL, &l->position)) return -1;
    snprintf(sub, sizeof sub, "%s.emission", field);
    return get_vec3(c, FIELD(j, "emission"), sub, 0, &l->emission);
}

static int load_lights(load_ctx *c, const cJSON *j, scene_desc *d)
{
    char field[64];
    int n = cJSON_IsArray(j) ? cJSON_GetArraySize(j) : 1;
    if (!cJSON_IsArray(j) && !cJSON_IsObject(j))
        return fail(c, "pointlight", "expected an object or an array, found %s", type_name(j));
    if (n < 1) return fail(c, "pointlight", "the array of lights is empty");
    if (n > MAX_LIGHTS) return fail(c, "pointlight", "more than %d lights", MAX_LIGHTS);
    d->lights = calloc((size_t)n, sizeof *d->lights);
    if (!d->lights) return fail(c, "pointlight", "out of memory");
    d->light_count = n;
    if (!cJSON_IsArray(j)) return load_light(c, j, "pointlight", &d->lights[0]);
    for (int i = 0; i < n; i++) {
        snprintf(field, sizeof field, "pointlight[%d]", i);
        if (load_light(c, cJSON_GetArrayItem(j, i), field, &d->lights[i])) return -1;
    }
    return 0;
}

/* Reads the kind-specific "params" of object `o` into o->p. */
static int load_params(load_ctx *c, const cJSON *j, const char *field, object_desc *o)
{
    char sub[128];
    if (o->kind == KIND_CONE) {
        /* the one kind whose params are a bare array [r1, r2, h] */
        real v[3];
        if (!cJSON_IsArray(j))
            return fail(c, field, "expected an array [r1, r2, h], found %s", type_name(j));
        if (cJSON_GetArraySize(j) != 3)
            return fail(c, field, "expected 3 numbers [r1, r2, h], found %d",
                        cJSON_GetArraySize(j));
        for (int i = 0; i < 3; i++) {
            snprintf(sub, sizeof sub, "%s[%d]", field, i);
            if (get_number(c, cJSON_GetArrayItem(j, i), sub, 0, i == 2, HUGE_VAL, &v[i]))
                return -1;
        }
        if (v[0] == 0 && v[1] == 0) return fail(c, field, "r1 and r2 are both 0");
        o->p.cone.r1 = v[0], o->p.cone.r2 = v[1], o->p.cone.h = v[2];
        return 0;
    }
    if (!cJSON_IsObject(j)) return fail(c, field, "expected an object, found %s", type_name(j));
#define NUMBER(name, lo, lo_open, dst)                                                        \
    (snprintf(sub, sizeof sub, "%s.%s", field, name),                                       \
     get_number(c, FIELD(j, name), sub, lo, lo_open, HUGE_VAL, dst))
    switch (o->kind) {
    case KIND_PLANE:
        snprintf(sub, sizeof sub, "%s.normal", field);
        if (get_vec3(c, FIELD(j, "normal"), sub, -HUGE_VAL, &o->p.plane.normal)) return -1;
        {
            /* in double: the squared length of a float vector may overflow a float */
            double nx = o->p.plane.normal.x, ny = o->p.plane.normal.y;
            double nz = o->p.plane.normal.z, len = sqrt(nx * nx + ny * ny + nz * nz);
            if (!(len > 1e-12)) return fail(c, sub, "must not be the zero vector");
            o->p.plane.normal = v3((real)(nx / len), (real)(ny / len), (real)(nz / len));
        }
        return NUMBER("displacement", -HUGE_VAL, 0, &o->p.plane.displacement);
    case KIND_SPHERE: return NUMBER("radius", 0, 1, &o->p.sphere.radius);
    case KIND_BOX:
        snprintf(sub, sizeof sub, "%s.extents", field);
        return get_vec3(c, FIELD(j, "extents"), sub, 0, &o->p.box.extents);
    case KIND_TORUS:
        if (NUMBER("r1", 0, 0, &o->p.torus.r1)) return -1;
        return NUMBER("r2", 0, 1, &o->p.torus.r2);
    case KIND_OCTAHEDRON: return NUMBER("s", 0, 1, &o->p.octahedron.s);
    default: return fail(c, field, "internal error: unhandled kind");
    }
#undef NUMBER
}

static int load_object(load_ctx *c, const cJSON *j, int index, object_desc *o)
{
    char field[64], sub[96];
    snprintf(field, sizeof field, "objects[%d]", index);
    if (!cJSON_IsObject(j)) return fail(c, field, "expected an object, found %s", type_name(j));
    const cJSON *kind = FIELD(j, "kind");
    snprintf(sub, sizeof sub, "%s.kind", field);
    if (!cJSON_IsString(kind))
        return fail(c, sub, "expected a string, found %s", type_name(kind));
    o->kind = KIND_COUNT;
    for (int k = 0; k < KIND_COUNT; k++)
        if (strcmp(kind->valuestring, shape_kind_names[k]) == 0) o->kind = (shape_kind)k;
    if (o->kind == KIND_COUNT) {
        /* the name is the file's: shown as printable ASCII, so the message stays one line */
        char shown[41];
        size_t n = 0;
        for (const char *k = kind->valuestring; *k && n < sizeof shown - 1; k++, n++)
            shown[n] = *k >= 0x20 && *k < 0x7f ? *k : '?';
        shown[n] = 0;
        return fail(c, sub, "unknown kind \"%s\" (expected plane, sphere, box, torus, "
                    "cone or octahedron)", shown);
    }
    /* planes ignore position and rotation, so the file may leave them out */
    int optional = o->kind == KIND_PLANE;
    const char *vec_names[2] = {"position", "rotation"};
    vec3 *vec_dst[2] = {&o->position, &o->rotation};
    for (int i = 0; i < 2; i++) {
        const cJSON *v = FIELD(j, vec_names[i]);
        snprintf(sub, sizeof sub, "%s.%s", field, vec_names[i]);
        *vec_dst[i] = v3(0, 0, 0);
        if ((v || !optional) && get_vec3(c, v, sub, -HUGE_VAL, vec_dst[i])) return -1;
    }
    snprintf(sub, sizeof sub, "%s.reflection", field);
    if (get_number(c, FIELD(j, "reflection"), sub, 0, 0, 1, &o->mat.reflection)) return -1;
    snprintf(sub, sizeof sub, "%s.shininess", field);
    if (get_number(c, FIELD(j, "shininess"), sub, 0, 0, HUGE_VAL, &o->mat.shininess)) return -1;
    snprintf(sub, sizeof sub, "%s.color", field);
    if (get_vec3(c, FIELD(j, "color"), sub, 0, &o->mat.color)) return -1;
    snprintf(sub, sizeof sub, "%s.params", field);
    return load_params(c, FIELD(j, "params"), sub, o);
}

int scene_parse(const char *name, const char *json, size_t len, scene_desc *out, char *err,
                size_t errlen)
{
    load_ctx c = {name, err, errlen};
    memset(out, 0, sizeof *out);
    const char *end = NULL;
    cJSON *root = cJSON_ParseWithLengthOpts(json, len, &end, 0);
    if (!root) {
        size_t at = end && end >= json ? (size_t)(end - json) : 0;
        fail(&c, "JSON", "malformed or truncated JSON, or nesting deeper than %d, near byte %zu",
             CJSON_NESTING_LIMIT, at);
        return -1;
    }
    /* cJSON stops after the first value; anything but white space after it is an error */
    while (end < json + len && (*end == ' ' || *end == '\t' || *end == '\n' || *end == '\r'))
        end++;
    if (end < json + len) {
        fail(&c, "JSON", "unexpected text after the top-level value, near byte %zu",
             (size_t)(end - json));
        cJSON_Delete(root);
        return -1;
    }
    int rc = -1;
    const cJSON *objs = FIELD(root, "objects");
    if (!cJSON_IsObject(root)) {
        fail(&c, "JSON", "the top level must be an object, found %s", type_name(root));
    } else if (load_camera(&c, FIELD(root, "camera"), &out->camera) == 0 &&
               load_lights(&c, FIELD(root, "pointlight"), out) == 0) {
        if (!cJSON_IsArray(objs)) {
            fail(&c, "objects", "expected an array, found %s", type_name(objs));
        } else if (cJSON_GetArraySize(objs) > MAX_OBJECTS) {
            fail(&c, "objects", "more than %d objects", MAX_OBJECTS);
        } else {
            int n = cJSON_GetArraySize(objs), i = 0;
            out->objects = calloc((size_t)(n ? n : 1), sizeof *out->objects);
            if (!out->objects) fail(&c, "objects", "out of memory");
            out->object_count = n;
            const cJSON *o;
            rc = out->objects ? 0 : -1;
            cJSON_ArrayForEach(o, objs)
            {
                if (rc || (rc = load_object(&c, o, i, &out->objects[i]))) break;
                i++;
            }
        }
    }
    cJSON_Delete(root);
    if (rc) scene_desc_free(out);
    return rc;
}

int scene_load(const char *path, scene_desc *out, char *err, size_t errlen)
{
    load_ctx c = {path, err, errlen};
    memset(out, 0, sizeof *out);
    FILE *f = fopen(path, "rb");
    if (!f) return fail(&c, "file", "cannot open: %s", strerror(errno));
    char *buf = malloc(MAX_SCENE_BYTES + 1);
    size_t len = buf ? fread(buf, 1, MAX_SCENE_BYTES + 1, f) : 0;
    int read_error = ferror(f);
    fclose(f);
    if (!buf) return fail(&c, "file", "out of memory");
    int rc;
    if (read_error)
        rc = fail(&c, "file", "cannot read (is it a directory?)");
    else if (len > MAX_SCENE_BYTES)
        rc = fail(&c, "file", "larger than %d MiB", MAX_SCENE_BYTES >> 20);
    else if (len == 0)
        rc = fail(&c, "file", "empty file");
    else
        rc = scene_parse(path, buf, len, out, err, errlen);
    free(buf);
    return rc;
}

void scene_desc_free(scene_desc *d)
{
    free(d->lights);
    free(d->objects);
    memset(d, 0, sizeof *d);
}
