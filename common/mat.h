/* mat.h: rotation matrices and rigid transforms.
 *
 * Convention (the course's scene format): rotations are in degrees and an
 * object's rotation is R = Rz(z) * Ry(y) * Rx(x), applied before the
 * translation, so p_world = R * p_object + position and
 * p_object = R^T * (p_world - position). Matrices are row-major. */
#ifndef MAT_H
#define MAT_H

#include "vec.h"

typedef struct {
    real m[3][3];
} mat3;

typedef struct {
    real m[4][4];
} mat4;

/* R = Rz(deg.z) * Ry(deg.y) * Rx(deg.x) */
mat3 mat3_rotation_deg(vec3 deg);
mat3 mat3_transpose(mat3 a);
mat3 mat3_mul(mat3 a, mat3 b);

/* The 4x4 world->object matrix [R^T | -R^T position] of an object. */
mat4 mat4_world_to_object(vec3 position, vec3 rotation_deg);

static inline vec3 mat3_apply(const mat3 *a, vec3 v)
{
    FLOPS(MUL, 3);
    FLOPS_MADD(6);
    WORK(WORK_MVM, 1);
    return v3(a->m[0][0] * v.x + a->m[0][1] * v.y + a->m[0][2] * v.z,
              a->m[1][0] * v.x + a->m[1][1] * v.y + a->m[1][2] * v.z,
              a->m[2][0] * v.x + a->m[2][1] * v.y + a->m[2][2] * v.z);
}

/* a^T * v: with a = R^T (world -> object), this takes object-space
 * directions such as normals back to world space. */
static inline vec3 mat3_apply_transposed(const mat3 *a, vec3 v)
{
    FLOPS(MUL, 3);
    FLOPS_MADD(6);
    WORK(WORK_MVM, 1);
    return v3(a->m[0][0] * v.x + a->m[1][0] * v.y + a->m[2][0] * v.z,
              a->m[0][1] * v.x + a->m[1][1] * v.y + a->m[2][1] * v.z,
              a->m[0][2] * v.x + a->m[1][2] * v.y + a->m[2][2] * v.z);
}

/* The affine product with a 4x4 matrix, w = 1 (the last row is 0 0 0 1): per row
 * 3 multiplications and 3 additions, 18 flops in all, as many as mat3_apply() after
 * a subtraction (stage 2's to_object). */
static inline vec3 mat4_apply_point(const mat4 *a, vec3 p)
{
    FLOPS(MUL, 9);
    FLOPS(ADD, 9);
    WORK(WORK_MVM, 1);
    return v3(a->m[0][0] * p.x + a->m[0][1] * p.y + a->m[0][2] * p.z + a->m[0][3],
              a->m[1][0] * p.x + a->m[1][1] * p.y + a->m[1][2] * p.z + a->m[1][3],
              a->m[2][0] * p.x + a->m[2][1] * p.y + a->m[2][2] * p.z + a->m[2][3]);
}

#endif
