/* Lab 5, object-space rays: no matrix in the step loop, and the same march. */
#include "marchtest.h"

/* Stage 4 transforms the point into each shape's space at every step (1 per step and
 * object); transforming each ray once leaves two products per ray and object. */
Test(lab5, matrix_vector_products_per_step_fall_below_a_quarter_of_the_objects)
{
    work_counts w = render_counts("scenes/mixed_50.json", 48, 27);
    double per_step = w.mvm / w.steps / w.objects;
    cr_expect_leq(per_step, 0.25, "%.3f matrix-vector products per step and object (stage "
                  "4: 1.0); transform each ray once, not each point", per_step);
}

/* The same rays marched the world-space way, by brute force in the test (marchtest.h). */
Test(lab5, object_space_march_hits_what_the_world_space_march_hits)
{
    expect_march_hits_the_world_space_march(5, 60, 600);
}
