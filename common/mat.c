/* mat.c: building rotation matrices from the scene file's Euler angles. */
#include "mat.h"

#define PI_R ((real)3.14159265358979323846)

mat3 mat3_mul(mat3 a, mat3 b)
{
    mat3 c;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            c.m[i][j] = a.m[i][0] * b.m[0][j] + a.m[i][1] * b.m[1][j] + a.m[i][2] * b.m[2][j];
    return c;
}

mat3 mat3_transpose(mat3 a)
{
    mat3 t;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            t.m[i][j] = a.m[j][i];
    return t;
}

mat3 mat3_rotation_deg(vec3 deg)
{
    /* whole turns first (exact in float): 3e38 degrees would overflow to inf radians */
    deg = v3(fmod(deg.x, 360), fmod(deg.y, 360), fmod(deg.z, 360));
    real x = deg.x * PI_R / 180, y = deg.y * PI_R / 180, z = deg.z * PI_R / 180;
    real cx = cos(x), sx = sin(x), cy = cos(y), sy = sin(y), cz = cos(z), sz = sin(z);
    mat3 rx = {{{1, 0, 0}, {0, cx, -sx}, {0, sx, cx}}};
    mat3 ry = {{{cy, 0, sy}, {0, 1, 0}, {-sy, 0, cy}}};
    mat3 rz = {{{cz, -sz, 0}, {sz, cz, 0}, {0, 0, 1}}};
    return mat3_mul(rz, mat3_mul(ry, rx));
}

mat4 mat4_world_to_object(vec3 position, vec3 rotation_deg)
{
    mat3 rt = mat3_transpose(mat3_rotation_deg(rotation_deg));
    mat4 w = {{{0}}};
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            w.m[i][j] = rt.m[i][j];
        w.m[i][3] = -(rt.m[i][0] * position.x + rt.m[i][1] * position.y +
                      rt.m[i][2] * position.z);
    }
    w.m[3][3] = 1;
    return w;
}
