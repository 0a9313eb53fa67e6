/* shade.c: the course's shading model. */
#include "params.h"
#include "shade.h"

vec3 shade(const scene *s, ray r, hit h, vec3 n, const float *shadow_of)
{
    const material *m = &s->objects[h.id].mat;
    vec3 p = v3_madd(r.origin, r.dir, h.t);
    vec3 wo = v3_scale(r.dir, -1);
    real ks = K_SPECULAR_PER_REFLECTION * m->reflection;
    vec3 ambient = v3(0, 0, 0), lo = v3(0, 0, 0);
    for (int i = 0; i < s->light_count; i++) {
        real dist, dist2;
        vec3 wi = toward_light(&s->lights[i], p, &dist, &dist2);
        /* radiance arriving from a point light: intensity / (4 pi r^2) */
        vec3 li = v3_scale(s->lights[i].emission, 1 / (4 * (real)3.14159265358979 * dist2));
        FLOPS(DIV, 1);
        FLOPS(MUL, 2);
        ambient = v3_add(ambient, li); /* every light also feeds the ambient term */
        real cos_i = v3_dot(n, wi);
        FLOPS(CMP, 1);
        if (cos_i <= 0) continue;
        real shadow = shadow_of[i];
        FLOPS(CMP, 1);
        if (shadow <= HIT_EPS) continue;
        vec3 lit = v3_scale(li, shadow);
        lo = v3_add(lo, v3_scale(v3_mul(lit, m->color), K_DIFFUSE * cos_i));
        vec3 wr = v3_sub(v3_scale(n, 2 * cos_i), wi); /* mirror direction of wi */
        real spec = pow(real_max(0, v3_dot(wr, wo)), m->shininess);
        lo = v3_add(lo, v3_scale(lit, ks * spec));
        FLOPS(POW, 1);
        FLOPS(MUL, 3);
        FLOPS(CMP, 1);
    }
    lo = v3_add(lo, v3_scale(v3_mul(ambient, m->color), K_AMBIENT));
    real fog = exp(-FOG_SIGMA * h.t * h.t * h.t);
    FLOPS(EXP, 1);
    FLOPS(MUL, 3);
    return v3_scale(lo, fog);
}
