/* shade.c: the course's shading model. */
#include "params.h"
#include "shade.h"

vec3 shade(const scene *s, object_rays *shadow_rays, ray r, hit h, vec3 n)
{
    const material *m = &s->objects[h.id].mat;
    vec3 p = v3_madd(r.origin, r.dir, h.t);
    vec3 wo = v3_scale(r.dir, -1);
    real ks = K_SPECULAR_PER_REFLECTION * m->reflection;
    vec3 ambient = v3(0, 0, 0), lo = v3(0, 0, 0);
    for (int i = 0; i < s->light_count; i++) {
        vec3 to_light = v3_sub(s->lights[i].position, p);
        real dist2 = v3_length2(to_light), dist = sqrt(dist2);
        vec3 wi = v3_scale(to_light, 1 / dist);
        /* radiance arriving from a point light: intensity / (4 pi r^2) */
        vec3 li = v3_scale(s->lights[i].emission, 1 / (4 * (real)3.14159265358979 * dist2));
        FLOPS(SQRT, 1);
        FLOPS(DIV, 2);
        FLOPS(MUL, 2);
        ambient = v3_add(ambient, li); /* every light also feeds the ambient term */
        real cos_i = v3_dot(n, wi);
        FLOPS(CMP, 1);
        if (cos_i <= 0) continue;
        COUNT_PHASE(PHASE_MARCH);
        // TODO(lab7): the shadow rays of a tile together, per light: cull() for the cone
        // TODO(lab7): from the ball about its hit points to the light, then packets
        real shadow = march_shadow(s, shadow_rays, p, wi, dist);
        COUNT_PHASE(PHASE_SHADE);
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
