/* scene_desc.h: a scene as the file describes it, validated, before any
 * stage turns it into its own representation. Units: world space, degrees. */
#ifndef SCENE_DESC_H
#define SCENE_DESC_H

#include <stddef.h>

#include "vec.h"

typedef enum {
    KIND_PLANE,
    KIND_SPHERE,
    KIND_BOX,
    KIND_TORUS,
    KIND_CONE,
    KIND_OCTAHEDRON,
    KIND_COUNT
} shape_kind;

extern const char *const shape_kind_names[KIND_COUNT];

typedef struct {
    vec3 color;       /* diffuse albedo, each channel in [0, 1] */
    real reflection;  /* scales the specular term: ks = 0.4 * reflection */
    real shininess;   /* Phong exponent */
} material;

/* The size parameters of each kind, in object space. */
typedef union {
    struct { vec3 normal; real displacement; } plane; /* unit normal; n.p = displacement */
    struct { real radius; } sphere;
    struct { vec3 extents; } box;                      /* half-extents */
    struct { real r1, r2; } torus;                     /* ring radius, tube radius */
    struct { real r1, r2, h; } cone;                   /* radius at y=-h, at y=+h */
    struct { real s; } octahedron;                     /* vertex distance */
} shape_params;

typedef struct {
    shape_kind kind;
    vec3 position;    /* world space; unused by planes */
    vec3 rotation;    /* degrees, R = Rz Ry Rx; unused by planes and spheres */
    material mat;
    shape_params p;
} object_desc;

typedef struct {
    vec3 position;    /* world space */
    vec3 emission;    /* radiant intensity per channel */
} light_desc;

typedef struct {
    real fov;         /* vertical field of view, degrees, in (0, 180) */
    vec3 position;
    vec3 rotation;    /* degrees; the camera looks along its +z axis */
} camera_desc;

typedef struct {
    camera_desc camera;
    light_desc *lights;
    int light_count;
    object_desc *objects;
    int object_count;
} scene_desc;

/* Reads and validates a scene file. On failure returns -1 and writes one line,
 * "PATH: FIELD: problem", into err; *out is then empty and needs no free. */
int scene_load(const char *path, scene_desc *out, char *err, size_t errlen);

/* The same, from JSON text in memory (`name` is used in error messages). */
int scene_parse(const char *name, const char *json, size_t len, scene_desc *out,
                char *err, size_t errlen);

void scene_desc_free(scene_desc *d);

#endif
