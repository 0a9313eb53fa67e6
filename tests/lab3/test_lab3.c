/* Lab 3, sqrt avoidance: the square roots of the march fall, the distances do not. */
#include "labtest.h"

/* Stage 2 takes 1.37 square roots per exact evaluation on this scene: one per sphere,
 * box and octahedron, two per torus and cone. Comparing squares leaves the root that
 * tori and cones need for length(p.xz), and one per new minimum. */
Test(lab3, march_square_roots_per_evaluation_fall_by_60_percent_on_a_mixed_scene)
{
    work_counts w = render_counts("scenes/mixed_50.json", 48, 27);
    double per_eval = w.march_sqrt / w.exact;
    cr_expect_leq(per_eval, 0.55, "%.3f square roots per exact distance evaluation in the "
                  "march (stage 2: 1.37); compare squared distances first", per_eval);
}

/* Spheres need no root at all unless they become the nearest. */
Test(lab3, march_square_roots_per_evaluation_fall_by_90_percent_on_spheres)
{
    work_counts w = render_counts("scenes/spheres_50.json", 48, 27);
    double per_eval = w.march_sqrt / w.exact;
    cr_expect_leq(per_eval, 0.1, "%.3f square roots per exact evaluation (stage 2: 0.98)",
                  per_eval);
}

/* Avoiding the root must not change any distance: the nearest distance and object are
 * exactly those of the full evaluation, at random points around random objects. */
Test(lab3, nearest_distance_and_object_equal_the_full_evaluation)
{
    expect_nearest_equals_full_evaluation(3, 60);
}
