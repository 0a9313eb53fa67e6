/* nan_check.c: the renderer's finite checks must survive -ffast-math.
 *
 * Built with each compiler and optimisation level of the compiler matrix
 * (make stress). -ffinite-math-only lets a compiler assume that no value is
 * NaN or Inf and delete isfinite() and x != x tests; common/real.h tests the
 * bits instead. The NaN and Inf here come from values the compiler cannot see
 * (the argument count), so nothing is folded at compile time. Exit status:
 * the number of checks that failed. */
#include <stdio.h>

#include "image.h"
#include "real.h"
#include "vec.h"

static int failures;

static void expect(int ok, const char *what)
{
    if (!ok) {
        printf("FAIL: %s\n", what);
        failures++;
    }
}

int main(int argc, char **argv)
{
    (void)argv;
    volatile real zero = (real)(argc - 1); /* 0 at run time, unknown at compile time */
    real nan = zero / zero, inf = 1 / zero, one = zero + 1;
    expect(!real_is_finite(nan), "real_is_finite(NaN) is false");
    expect(!real_is_finite(inf), "real_is_finite(+Inf) is false");
    expect(!real_is_finite(-inf), "real_is_finite(-Inf) is false");
    expect(real_is_finite(one), "real_is_finite(1) is true");
    expect(!v3_is_finite(v3(one, nan, one)), "v3_is_finite with a NaN component is false");
    expect(v3_is_finite(v3(one, one, one)), "v3_is_finite(1, 1, 1) is true");
    expect(image_to_byte(nan) == 0, "image_to_byte(NaN) is 0");
    /* the driver's count, as common/main.c computes it */
    vec3 colors[4] = {v3(one, one, one), v3(nan, 0, 0), v3(0, inf, 0), v3(0, 0, one)};
    real depth[4] = {one, one, one, nan};
    int nonfinite = 0;
    for (int i = 0; i < 4; i++)
        nonfinite += !v3_is_finite(colors[i]) || !real_is_finite(depth[i]);
    expect(nonfinite == 3, "the nonfinite count of 3 bad pixels in 4 is 3");
    /* a normal of a zero gradient, the way v3_normalize computes it */
    vec3 n = v3_normalize(v3(zero, zero, zero));
    expect(!v3_is_finite(n), "normalising a zero vector is counted as non-finite");
    printf("%s: %d failure(s)\n", failures ? "FAIL" : "ok", failures);
    return failures;
}
