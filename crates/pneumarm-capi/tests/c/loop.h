/* What the closed-loop test programs share: the message buffer every call writes into, a
 * CHECK that ends the program on any status but PA_OK, and the minimum-jerk reference (plain
 * arithmetic, so C and the Rust side of tests/c_programs.rs compute the same bits). */
#ifndef PNEUMARM_TEST_LOOP_H
#define PNEUMARM_TEST_LOOP_H

#include "pneumarm.h"

#include <stdio.h>

static char msg[256];

#define CHECK(call)                                                                   \
  do {                                                                                \
    PaStatus status_ = (call);                                                        \
    if (status_ != PA_OK) {                                                           \
      fprintf(stderr, "line %d: %s: %s\n", __LINE__, pa_status_name(status_), msg); \
      return 1;                                                                       \
    }                                                                                 \
  } while (0)

/* Minimum-jerk move from 0 to `target` between `start` and `start + duration`, rest before
 * and after: position *p, velocity *v, acceleration *a at time t. */
static inline void min_jerk(double t, double start, double duration, double target, double *p,
                            double *v, double *a) {
  double tm = t < start ? 0.0 : t - start;
  int moving = tm > 0.0 && tm < duration;
  double s = tm < duration ? tm / duration : 1.0;
  double s2 = s * s, s3 = s2 * s;
  *p = target * (10.0 * s3 - 15.0 * s3 * s + 6.0 * s3 * s2);
  *v = moving ? target / duration * (30.0 * s2 - 60.0 * s3 + 30.0 * s3 * s) : 0.0;
  *a = moving ? target / (duration * duration) * (60.0 * s - 180.0 * s2 + 120.0 * s3) : 0.0;
}

#endif
