/* normal_fd.h: numerical normals by central differences of the stage's
 * scene_object_distance(): six distance calls. Stage 1 uses them; later stages
 * use analytic normals and keep these behind -DNORMALS_NUMERIC=1 for the
 * accuracy study. */
#ifndef NORMAL_FD_H
#define NORMAL_FD_H

#include "stage.h"

vec3 normal_by_differences(const scene *s, int index, vec3 p, real t);

#endif
