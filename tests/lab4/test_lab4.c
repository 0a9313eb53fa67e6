/* Lab 4, enclosing spheres: the bound must hold, the early exit must change nothing,
 * and exact evaluations must fall. */
#include "labtest.h"
#include "sdf.h" /* enclosing_radius(), the stage's own */

/* Every surface point lies inside the enclosing sphere: the closest surface points of
 * the ground truth, seen from random points around random objects of every kind. */
Test(lab4, enclosing_radius_contains_every_surface_point)
{
    rng r = rng_seeded(4);
    const shape_kind kinds[] = {KIND_SPHERE, KIND_BOX, KIND_TORUS, KIND_CONE,
                                KIND_OCTAHEDRON};
    for (int n = 0; n < 200; n++) {
        object_desc o = random_object(&r, kinds[n % 5]);
        truth_obj t = truth_of(&o);
        double radius = enclosing_radius(o.kind, &o.p);
        for (int i = 0; i < 200; i++) {
            dvec p = random_point_near(&r, &t, i);
            dvec c = truth_at(&t, p).closest;
            double from_centre = dv_len(dv_sub(c, t.pos));
            cr_assert_leq(from_centre, radius * (1 + 1e-5) + 1e-6,
                          "%s %d: surface point at %.6g from the centre, enclosing radius "
                          "%.6g", shape_kind_names[o.kind], n, from_centre, radius);
        }
    }
}

/* Early termination skips only shapes that cannot be nearest: the same minimum and the
 * same nearest object as evaluating every shape exactly. */
Test(lab4, early_exit_gives_the_same_minimum_and_nearest_object)
{
    expect_nearest_equals_full_evaluation(44, 90);
}

/* Stage 3 evaluates every shape exactly at every step (1 per step and object). */
Test(lab4, exact_evaluations_per_step_fall_below_a_quarter_of_the_objects)
{
    work_counts w = render_counts("scenes/mixed_50.json", 48, 27);
    double per_step = w.exact / w.steps / w.objects;
    cr_expect_leq(per_step, 0.25, "%.3f exact evaluations per step and object (stage 3: "
                  "1.0); skip shapes whose enclosing sphere is no nearer than the best",
                  per_step);
    cr_expect_gt(w.bound, 0, "no enclosing-sphere tests were counted (WORK_BOUND)");
}
