/* test_loader.c: scene_load and scene_parse (common/scene_load.c) on bad and good input.
 *
 * Every bad input must return -1, leave the scene empty, and give one line that starts
 * with the file name and then names the field: "FILE: FIELD: problem". Scenes are
 * written with ' for " to keep them readable (J() turns them into JSON). */
#include <criterion/criterion.h>
#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "testlib.h"

#define NAME "bad.json"
/* Some values are out of range only once rounded to float (PRECISION=double keeps them). */
#define FLOAT_REAL (sizeof(real) == sizeof(float))

#define CAMERA                                                                              \
    "'camera': {'fov': 30, 'position': {'x': 0, 'y': 0, 'z': 0}, "                          \
    "'rotation': {'x': 0, 'y': 0, 'z': 0}}"
#define LIGHT_VALUE                                                                         \
    "{'position': {'x': 0, 'y': 100, 'z': 0}, 'emission': {'x': 200, 'y': 200, 'z': 200}}"
#define LIGHT "'pointlight': " LIGHT_VALUE

/* One object of each kind; the values are chosen so that each one can be replaced. */
static const char *const BASE =
    "{" CAMERA ", " LIGHT ", 'objects': ["
    "{'kind': 'plane', 'reflection': 0, 'shininess': 15, 'color': {'x': 1, 'y': 1, 'z': 1}, "
    "'params': {'normal': {'x': 0, 'y': 2, 'z': 0}, 'displacement': -3}}, "
    "{'kind': 'sphere', 'position': {'x': 1, 'y': 2, 'z': 15}, "
    "'rotation': {'x': 0, 'y': 0, 'z': 0}, 'reflection': 0.5, 'shininess': 15, "
    "'color': {'x': 0.1, 'y': 0.2, 'z': 0.3}, 'params': {'radius': 0.75}}, "
    "{'kind': 'box', 'position': {'x': -2, 'y': 0, 'z': 14}, "
    "'rotation': {'x': 10, 'y': 20, 'z': 30}, 'reflection': 0.25, 'shininess': 15, "
    "'color': {'x': 1, 'y': 0, 'z': 0}, 'params': {'extents': {'x': 1, 'y': 0.5, 'z': 0.4}}}, "
    "{'kind': 'torus', 'position': {'x': 3, 'y': 0, 'z': 16}, "
    "'rotation': {'x': 45, 'y': 0, 'z': 0}, 'reflection': 0, 'shininess': 16, "
    "'color': {'x': 0, 'y': 1, 'z': 0}, 'params': {'r1': 0.8, 'r2': 0.2}}, "
    "{'kind': 'cone', 'position': {'x': 0, 'y': -1, 'z': 13}, "
    "'rotation': {'x': 0, 'y': 0, 'z': 5}, 'reflection': 0, 'shininess': 15, "
    "'color': {'x': 0, 'y': 0, 'z': 1}, 'params': [0.6, 0.1, 0.9]}, "
    "{'kind': 'octahedron', 'position': {'x': -4, 'y': 1, 'z': 17}, "
    "'rotation': {'x': 0, 'y': 15, 'z': 0}, 'reflection': 1, 'shininess': 15, "
    "'color': {'x': 0.5, 'y': 0.5, 'z': 0.5}, 'params': {'s': 0.7}}"
    "]}";

/* A malloc'd copy of s with ' turned into ". */
static char *J(const char *s)
{
    char *j = strdup(s);
    cr_assert(j, "out of memory");
    for (char *c = j; *c; c++)
        if (*c == '\'') *c = '"';
    return j;
}

/* BASE with its one occurrence of `from` replaced by `to` (both in ' form). */
/* The base scene with `from` (which must occur once) replaced by `to`, and, unless
 * keep_rest, everything after it cut. */
static char *spliced(const char *from, const char *to, int keep_rest)
{
    const char *at = strstr(BASE, from);
    cr_assert(at, "test bug: \"%s\" is not in the base scene", from);
    cr_assert(!strstr(at + 1, from), "test bug: \"%s\" occurs twice in the base scene", from);
    size_t a = (size_t)(at - BASE), nf = strlen(from), nt = strlen(to);
    char *s = malloc(strlen(BASE) - nf + nt + 1);
    cr_assert(s, "out of memory");
    memcpy(s, BASE, a);
    memcpy(s + a, to, nt);
    strcpy(s + a + nt, keep_rest ? at + nf : "");
    char *j = J(s);
    free(s);
    return j;
}

static char *with(const char *from, const char *to) { return spliced(from, to, 1); }

/* The base scene up to `from`, then `to` instead of the rest. */
static char *cut_at(const char *from, const char *to) { return spliced(from, to, 0); }

/* The scene must be rejected with "NAME: FIELD: ..." on one line, and left empty. */
static void expect_error_n(const char *json, size_t len, const char *field, const char *what)
{
    scene_desc d;
    char err[512] = "";
    memset(&d, 0x5a, sizeof d);
    int rc = scene_parse(NAME, json, len, &d, err, sizeof err);
    cr_assert(rc == -1, "%s: scene_parse returned %d, expected -1", what, rc);
    cr_assert(d.objects == NULL && d.lights == NULL && d.object_count == 0 &&
                  d.light_count == 0, "%s: the scene is not empty after an error", what);
    char want[256];
    snprintf(want, sizeof want, NAME ": %s: ", field);
    cr_assert(strncmp(err, want, strlen(want)) == 0,
              "%s: message \"%s\", expected it to start with \"%s\"", what, err, want);
    cr_assert(strlen(err) > strlen(want), "%s: message \"%s\" says no problem", what, err);
    cr_assert(!strchr(err, '\n'), "%s: message \"%s\" is more than one line", what, err);
}

static void expect_error(char *json, const char *field, const char *what)
{
    expect_error_n(json, strlen(json), field, what);
    free(json);
}

/* Parses a good scene; the caller frees it with scene_desc_free. */
static scene_desc expect_ok(char *json, const char *what)
{
    scene_desc d;
    char err[512] = "";
    int rc = scene_parse("good.json", json, strlen(json), &d, err, sizeof err);
    free(json);
    cr_assert(rc == 0, "%s: rejected: %s", what, err);
    return d;
}

/* ---- malformed JSON ---- */

Test(loader, malformed_json)
{
    expect_error(J("{'camera': }"), "JSON", "a value missing");
    expect_error(J("{'camera' {}}"), "JSON", "a colon missing");
    expect_error(J("{camera: {}}"), "JSON", "an unquoted key");
    expect_error(J("{'a': 1,}"), "JSON", "a trailing comma");
    expect_error(with("'fov': 30", "'fov': 30 30"), "JSON", "two numbers");
    expect_error(J("{} {}"), "JSON", "two documents");
}

Test(loader, truncated_json)
{
    char *full = J(BASE);
    size_t n = strlen(full);
    expect_error_n(full, n / 2, "JSON", "the first half of a scene");
    expect_error_n(full, n - 1, "JSON", "a scene without its last brace");
    expect_error_n(full, 0, "JSON", "no bytes at all");
    free(full);
}

static char *nested(int depth, const char *open, const char *close)
{
    size_t no = strlen(open), nc = strlen(close);
    char *s = malloc((no + nc) * (size_t)depth + 1), *p = s;
    cr_assert(s, "out of memory");
    for (int i = 0; i < depth; i++, p += no) memcpy(p, open, no);
    for (int i = 0; i < depth; i++, p += nc) memcpy(p, close, nc);
    *p = 0;
    return s;
}

Test(loader, nesting_5000_deep)
{
    expect_error(nested(5000, "[", "]"), "JSON", "arrays 5000 deep");
    expect_error(nested(5000, "{\"a\":", "}"), "JSON", "objects 5000 deep");
}

Test(loader, top_level_not_an_object)
{
    expect_error(J("[1, 2]"), "JSON", "an array");
    expect_error(J("42"), "JSON", "a number");
    expect_error(J("'scene'"), "JSON", "a string");
    expect_error(J("null"), "JSON", "null");
    expect_error(J("true"), "JSON", "a boolean");
}

/* ---- missing fields ---- */

Test(loader, missing_fields)
{
    expect_error(J("{'pointlight': {}, 'objects': []}"), "camera", "no camera");
    expect_error(with("'fov': 30, ", ""), "camera.fov", "no fov");
    expect_error(with("'position': {'x': 0, 'y': 0, 'z': 0},", ""), "camera.position",
                 "no camera position");
    expect_error(with("'z': 0}, 'rotation': {'x': 0, 'y': 0, 'z': 0}}", "'z': 0}}"),
                 "camera.rotation", "no camera rotation");
    expect_error(with("'fov': 30, 'position': {'x': 0, ", "'fov': 30, 'position': {"),
                 "camera.position.x", "no x");
    expect_error(with(LIGHT ", ", ""), "pointlight", "no light");
    expect_error(with("'emission'", "'emissions'"), "pointlight.emission", "no emission");
    expect_error(cut_at(", 'objects'", "}"), "objects", "no objects");
    expect_error(with("'kind': 'sphere', ", ""), "objects[1].kind", "no kind");
    expect_error(with(", 'params': {'radius': 0.75}", ""), "objects[1].params", "no params");
    expect_error(with("'params': {'radius': 0.75}", "'params': {'r': 0.75}"),
                 "objects[1].params.radius", "no radius");
    expect_error(with("'kind': 'sphere', 'position': {'x': 1, 'y': 2, 'z': 15},",
                      "'kind': 'sphere',"), "objects[1].position", "a sphere without position");
    expect_error(with("'reflection': 0.25, ", ""), "objects[2].reflection", "no reflection");
    expect_error(with("'color': {'x': 0, 'y': 1, 'z': 0}, ", ""), "objects[3].color",
                 "no color");
    expect_error(with("'r1': 0.8, ", ""), "objects[3].params.r1", "no r1");
    expect_error(with("{'s': 0.7}", "{}"), "objects[5].params.s", "no s");
    expect_error(with("'extents': {'x': 1, 'y': 0.5, 'z': 0.4}", "'size': 1"),
                 "objects[2].params.extents", "no extents");
    expect_error(with(", 'displacement': -3", ""), "objects[0].params.displacement",
                 "no displacement");
}

/* ---- wrong types ---- */

Test(loader, wrong_types)
{
    expect_error(with("'fov': 30", "'fov': '30'"), "camera.fov", "fov as a string");
    expect_error(with("'fov': 30", "'fov': null"), "camera.fov", "fov null");
    expect_error(J("{'camera': [], 'pointlight': {}, 'objects': []}"), "camera",
                 "camera as an array");
    expect_error(with("'position': {'x': 0, 'y': 0, 'z': 0},", "'position': [0, 0, 0],"),
                 "camera.position", "position as an array");
    expect_error(with("'position': {'x': 0, 'y': 100, 'z': 0}", "'position': 5"),
                 "pointlight.position", "light position as a number");
    expect_error(with("'y': 100", "'y': true"), "pointlight.position.y", "y as a boolean");
    expect_error(with(" 'objects': [", " 'objects': {'list': ["), "JSON",
                 "an unbalanced object");
    expect_error(cut_at("'objects': [", "'objects': {}}"), "objects", "objects as an object");
    expect_error(with("'kind': 'sphere'", "'kind': 1"), "objects[1].kind", "kind a number");
    expect_error(with("'radius': 0.75", "'radius': '0.75'"), "objects[1].params.radius",
                 "radius as a string");
    expect_error(with("{'radius': 0.75}", "[0.75]"), "objects[1].params",
                 "sphere params as an array");
    expect_error(with("[0.6, 0.1, 0.9]", "{'r1': 0.6, 'r2': 0.1, 'h': 0.9}"),
                 "objects[4].params", "cone params as an object");
    expect_error(with("[0.6, 0.1, 0.9]", "[0.6, '0.1', 0.9]"), "objects[4].params[1]",
                 "a cone radius as a string");
    expect_error(with("'color': {'x': 0.1, 'y': 0.2, 'z': 0.3}", "'color': 0.5"),
                 "objects[1].color", "color as a number");
    expect_error(with("'reflection': 0.5", "'reflection': false"), "objects[1].reflection",
                 "reflection a boolean");
    expect_error(with("'shininess': 16", "'shininess': [16]"), "objects[3].shininess",
                 "shininess an array");
    expect_error(with("{'kind': 'plane'", "7, {'kind': 'plane'"), "objects[0]",
                 "an object that is a number");
    expect_error(with(LIGHT, "'pointlight': 3"), "pointlight", "light as a number");
    expect_error(with(LIGHT, "'pointlight': 'lamp'"), "pointlight", "light as a string");
}

/* ---- values out of range ---- */

Test(loader, fov_out_of_range)
{
    expect_error(with("'fov': 30", "'fov': 0"), "camera.fov", "fov 0");
    expect_error(with("'fov': 30", "'fov': -10"), "camera.fov", "fov -10");
    expect_error(with("'fov': 30", "'fov': 180"), "camera.fov", "fov 180");
    if (FLOAT_REAL)
        expect_error(with("'fov': 30", "'fov': 179.999999999"), "camera.fov",
                     "fov 179.999999999 (180 in float)");
    expect_error(with("'fov': 30", "'fov': 720"), "camera.fov", "fov 720");
}

Test(loader, non_finite_numbers)
{
    expect_error(with("'fov': 30", "'fov': 1e999"), "camera.fov", "fov 1e999");
    expect_error(with("'radius': 0.75", "'radius': 1e999"), "objects[1].params.radius",
                 "radius 1e999");
    expect_error(with("'x': 1, 'y': 2, 'z': 15", "'x': -1e999, 'y': 2, 'z': 15"),
                 "objects[1].position.x", "position -1e999");
    if (FLOAT_REAL)
        expect_error(with("'x': 1, 'y': 2, 'z': 15", "'x': 1e39, 'y': 2, 'z': 15"),
                     "objects[1].position.x", "1e39, finite in double but not in float");
    expect_error(with("'displacement': -3", "'displacement': -1e999"),
                 "objects[0].params.displacement", "displacement -1e999");
}

Test(loader, sizes_out_of_range)
{
    expect_error(with("'radius': 0.75", "'radius': -1"), "objects[1].params.radius",
                 "negative radius");
    expect_error(with("'radius': 0.75", "'radius': 0"), "objects[1].params.radius",
                 "zero radius");
    expect_error(with("'radius': 0.75", "'radius': -0.0"), "objects[1].params.radius",
                 "radius -0");
    if (FLOAT_REAL)
        expect_error(with("'radius': 0.75", "'radius': 1e-300"), "objects[1].params.radius",
                     "radius 1e-300, which is 0 in float");
    expect_error(with("'y': 0.5, 'z': 0.4", "'y': -0.5, 'z': 0.4"),
                 "objects[2].params.extents.y", "negative extent");
    expect_error(with("'r2': 0.2", "'r2': 0"), "objects[3].params.r2", "torus r2 0");
    expect_error(with("'r1': 0.8", "'r1': -0.8"), "objects[3].params.r1", "torus r1 < 0");
    expect_error(with("'s': 0.7", "'s': 0"), "objects[5].params.s", "octahedron s 0");
    expect_error(with("'s': 0.7", "'s': -1"), "objects[5].params.s", "octahedron s < 0");
    expect_error(with("'x': 200,", "'x': -1,"), "pointlight.emission.x", "negative emission");
    expect_error(with("'x': 0.1, 'y'", "'x': -0.1, 'y'"), "objects[1].color.x",
                 "negative colour");
}

Test(loader, zero_plane_normal)
{
    expect_error(with("'normal': {'x': 0, 'y': 2, 'z': 0}", "'normal': {'x': 0, 'y': 0, 'z': 0}"),
                 "objects[0].params.normal", "a zero normal");
    expect_error(with("'normal': {'x': 0, 'y': 2, 'z': 0}",
                      "'normal': {'x': 0, 'y': 1e-30, 'z': 0}"),
                 "objects[0].params.normal", "a normal of length 1e-30");
}

Test(loader, cone_params)
{
    expect_error(with("[0.6, 0.1, 0.9]", "[0.6, 0.1]"), "objects[4].params", "2 numbers");
    expect_error(with("[0.6, 0.1, 0.9]", "[0.6, 0.1, 0.9, 1]"), "objects[4].params",
                 "4 numbers");
    expect_error(with("[0.6, 0.1, 0.9]", "[]"), "objects[4].params", "no numbers");
    expect_error(with("[0.6, 0.1, 0.9]", "[0.6, 0.1, 0]"), "objects[4].params[2]", "h = 0");
    expect_error(with("[0.6, 0.1, 0.9]", "[0.6, 0.1, -1]"), "objects[4].params[2]", "h < 0");
    expect_error(with("[0.6, 0.1, 0.9]", "[0, 0, 0.9]"), "objects[4].params",
                 "both radii 0");
    expect_error(with("[0.6, 0.1, 0.9]", "[-0.6, 0.1, 0.9]"), "objects[4].params[0]",
                 "r1 < 0");
}

Test(loader, reflection_out_of_range)
{
    expect_error(with("'reflection': 0.5", "'reflection': -0.5"), "objects[1].reflection",
                 "negative reflection");
    expect_error(with("'reflection': 0.5", "'reflection': 1.5"), "objects[1].reflection",
                 "reflection above 1");
}

Test(loader, unknown_kind)
{
    expect_error(with("'kind': 'sphere'", "'kind': 'cylinder'"), "objects[1].kind",
                 "a cylinder");
    expect_error(with("'kind': 'sphere'", "'kind': 'Sphere'"), "objects[1].kind",
                 "a capital letter");
    expect_error(with("'kind': 'sphere'", "'kind': ''"), "objects[1].kind", "an empty kind");
}

Test(loader, lights)
{
    expect_error(with(LIGHT, "'pointlight': []"), "pointlight", "an empty array of lights");
    expect_error(with(LIGHT, "'pointlight': [" LIGHT_VALUE ", 4]"), "pointlight[1]",
                 "a light that is a number");
    expect_error(with(LIGHT, "'pointlight': [" LIGHT_VALUE ", {'position': "
                      "{'x': 0, 'y': 0, 'z': 0}}]"), "pointlight[1].emission",
                 "a light without emission");
}

Test(loader, message_fits_a_small_buffer)
{
    char *json = with("'radius': 0.75", "'radius': -1");
    char full[512], err[12];
    scene_desc d;
    cr_assert(scene_parse(NAME, json, strlen(json), &d, full, sizeof full) == -1);
    memset(err, 'x', sizeof err);
    cr_assert(scene_parse(NAME, json, strlen(json), &d, err, sizeof err) == -1);
    free(json);
    cr_assert(memchr(err, 0, sizeof err), "the message is not terminated within the buffer");
    cr_assert(strlen(err) == sizeof err - 1 && strncmp(err, full, strlen(err)) == 0,
              "\"%s\" is not the start of \"%s\"", err, full);
}

/* ---- files that cannot be read ---- */

static void expect_file_error(const char *path, const char *what)
{
    scene_desc d;
    char err[512] = "", want[512];
    memset(&d, 0x5a, sizeof d);
    cr_assert(scene_load(path, &d, err, sizeof err) == -1, "%s: accepted", what);
    cr_assert(d.objects == NULL && d.lights == NULL, "%s: scene not empty", what);
    snprintf(want, sizeof want, "%s: file: ", path);
    cr_assert(strncmp(err, want, strlen(want)) == 0,
              "%s: message \"%s\", expected it to start with \"%s\"", what, err, want);
    cr_assert(!strchr(err, '\n'), "%s: message \"%s\" is more than one line", what, err);
}

Test(loader, unreadable_files)
{
    expect_file_error("/nonexistent/dir/scene.json", "a file that does not exist");
    char dir[] = "/tmp/test_loader_XXXXXX";
    cr_assert(mkdtemp(dir), "mkdtemp: %s", strerror(errno));
    expect_file_error(dir, "a directory");
    char empty[64];
    snprintf(empty, sizeof empty, "%s/empty.json", dir);
    FILE *f = fopen(empty, "w");
    cr_assert(f, "cannot create %s", empty);
    fclose(f);
    expect_file_error(empty, "an empty file");
    if (geteuid() != 0) { /* root reads files whatever their permissions */
        char locked[64];
        snprintf(locked, sizeof locked, "%s/locked.json", dir);
        f = fopen(locked, "w");
        cr_assert(f, "cannot create %s", locked);
        fputs("{}", f);
        fclose(f);
        chmod(locked, 0);
        expect_file_error(locked, "a file without read permission");
        unlink(locked);
    }
    unlink(empty);
    rmdir(dir);
}

Test(loader, file_errors_name_the_file_as_given)
{
    char dir[] = "/tmp/test_loader_XXXXXX";
    cr_assert(mkdtemp(dir), "mkdtemp: %s", strerror(errno));
    char path[96];
    snprintf(path, sizeof path, "%s/bad scene.json", dir);
    FILE *f = fopen(path, "w");
    cr_assert(f);
    char *json = with("'radius': 0.75", "'radius': -1");
    fputs(json, f);
    free(json);
    fclose(f);
    scene_desc d;
    char err[512] = "", want[160];
    cr_assert(scene_load(path, &d, err, sizeof err) == -1);
    snprintf(want, sizeof want, "%s: objects[1].params.radius: ", path);
    cr_assert(strncmp(err, want, strlen(want)) == 0, "message \"%s\", expected \"%s...\"",
              err, want);
    unlink(path);
    rmdir(dir);
}

/* ---- good input ---- */

static int close_to(real a, double b) { return fabs(a - b) <= 1e-6 * (1 + fabs(b)); }

Test(loader, base_scene_reads_every_value)
{
    scene_desc d = expect_ok(J(BASE), "the base scene");
    cr_assert(d.object_count == 6 && d.light_count == 1, "%d objects, %d lights",
              d.object_count, d.light_count);
    cr_assert(close_to(d.camera.fov, 30));
    cr_assert(close_to(d.lights[0].position.y, 100) && close_to(d.lights[0].emission.z, 200));
    for (int k = 0; k < KIND_COUNT; k++)
        cr_assert(d.objects[k].kind == (shape_kind)k, "objects[%d] has kind %d", k,
                  d.objects[k].kind);
    const object_desc *o = d.objects;
    cr_assert(close_to(o[0].p.plane.normal.x, 0) && close_to(o[0].p.plane.normal.y, 1) &&
                  close_to(o[0].p.plane.normal.z, 0), "the plane normal is not normalised");
    cr_assert(close_to(o[0].p.plane.displacement, -3));
    cr_assert(close_to(o[1].p.sphere.radius, 0.75) && close_to(o[1].position.z, 15));
    cr_assert(close_to(o[1].mat.reflection, 0.5) && close_to(o[1].mat.color.z, 0.3));
    cr_assert(close_to(o[2].p.box.extents.y, 0.5) && close_to(o[2].rotation.z, 30));
    cr_assert(close_to(o[3].p.torus.r1, 0.8) && close_to(o[3].p.torus.r2, 0.2));
    cr_assert(close_to(o[4].p.cone.r1, 0.6) && close_to(o[4].p.cone.r2, 0.1) &&
              close_to(o[4].p.cone.h, 0.9));
    cr_assert(close_to(o[5].p.octahedron.s, 0.7) && close_to(o[5].mat.shininess, 15));
    scene_desc_free(&d);
}

Test(loader, an_array_of_lights)
{
    scene_desc d = expect_ok(with(LIGHT, "'pointlight': [" LIGHT_VALUE ", {'position': "
                                  "{'x': 5, 'y': 6, 'z': 7}, 'emission': {'x': 1, 'y': 2, "
                                  "'z': 3}}]"), "two lights");
    cr_assert(d.light_count == 2, "%d lights", d.light_count);
    cr_assert(close_to(d.lights[1].position.z, 7) && close_to(d.lights[1].emission.y, 2));
    scene_desc_free(&d);
}

Test(loader, plane_without_position_or_rotation)
{
    /* the base scene's plane has neither; with them, it reads the same */
    scene_desc d = expect_ok(J(BASE), "a plane without position and rotation");
    cr_assert(d.objects[0].kind == KIND_PLANE);
    cr_assert(d.objects[0].position.x == 0 && d.objects[0].rotation.y == 0);
    scene_desc_free(&d);
    d = expect_ok(with("{'kind': 'plane', ", "{'kind': 'plane', 'position': {'x': 1, "
                       "'y': 2, 'z': 3}, 'rotation': {'x': 4, 'y': 5, 'z': 6}, "),
                  "a plane with position and rotation");
    cr_assert(close_to(d.objects[0].p.plane.normal.y, 1));
    scene_desc_free(&d);
}

Test(loader, cone_with_a_point)
{
    scene_desc d = expect_ok(with("[0.6, 0.1, 0.9]", "[0, 0.5, 1]"), "r1 = 0");
    cr_assert(d.objects[4].p.cone.r1 == 0 && close_to(d.objects[4].p.cone.r2, 0.5));
    scene_desc_free(&d);
    d = expect_ok(with("[0.6, 0.1, 0.9]", "[0.5, 0, 1]"), "r2 = 0");
    scene_desc_free(&d);
}

/* A plane normal whose squared length overflows float must still come out unit length
 * (or be rejected), never the zero vector. */
Test(loader, huge_plane_normal_is_normalised)
{
    scene_desc d;
    char err[512] = "";
    char *json = with("'normal': {'x': 0, 'y': 2, 'z': 0}",
                      "'normal': {'x': 0, 'y': 1e20, 'z': 0}");
    int rc = scene_parse(NAME, json, strlen(json), &d, err, sizeof err);
    free(json);
    if (rc != 0) {
        cr_assert(strstr(err, "objects[0].params.normal"), "rejected with \"%s\"", err);
        return;
    }
    vec3 n = d.objects[0].p.plane.normal;
    double len = sqrt((double)n.x * n.x + (double)n.y * n.y + (double)n.z * n.z);
    scene_desc_free(&d);
    cr_assert(fabs(len - 1) < 1e-6, "normal (0, 1e20, 0) became (%g, %g, %g)", n.x, n.y, n.z);
}

/* Every scene file in `dir` (relative to the repository root, where make runs the
 * tests) loads; returns how many, or -1 when the folder is absent. */
static int load_all(const char *dir, int *objects_seen)
{
    DIR *dp = opendir(dir);
    if (!dp) return -1;
    int count = 0;
    struct dirent *e;
    while ((e = readdir(dp))) {
        size_t n = strlen(e->d_name);
        if (n < 6 || strcmp(e->d_name + n - 5, ".json") != 0) continue;
        char path[512], err[512] = "";
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        scene_desc d;
        int rc = scene_load(path, &d, err, sizeof err);
        cr_assert(rc == 0, "%s: rejected: %s", path, err);
        cr_assert(d.object_count > 0 && d.light_count > 0, "%s: %d objects, %d lights", path,
                  d.object_count, d.light_count);
        *objects_seen += d.object_count;
        scene_desc_free(&d);
        count++;
    }
    closedir(dp);
    return count;
}

#define PAPER_SCENES "../shared/paper-scenes"

Test(loader, paper_scenes)
{
    int objects = 0, n = load_all(PAPER_SCENES, &objects);
    if (n < 0) {
        /* said on stderr too: Criterion shows a skip's reason only with --verbose */
        fprintf(stderr, "[SKIP] loader::paper_scenes: " PAPER_SCENES " (beside the "
                "repository, relative to its root) is absent\n");
        cr_skip_test("paper scenes not found: " PAPER_SCENES " is absent");
    }
    /* scene0 6, all 101, boxes 51, cones 31, octahedra 51, spheres 141, tori 101 */
    cr_assert(n >= 7, "only %d scene files in " PAPER_SCENES, n);
    cr_assert(n > 7 || objects == 482, "%d objects in the paper scenes, expected 482",
              objects);
}

Test(loader, committed_scenes)
{
    int objects = 0, n = load_all("scenes", &objects);
    cr_assert(n > 0, "no scenes/*.json found (the tests run from the repository root)");
}
