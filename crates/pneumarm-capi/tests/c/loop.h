/* What the closed-loop test programs share: the message buffer every call writes into, a
 * CHECK that ends the program on any status but PA_OK, the minimum-jerk reference and the
 * encoder's rounding (plain arithmetic, so C and the Rust side of tests/c_programs.rs compute
 * the same bits), the antagonistic test joint and the supervisor's last line. */
#ifndef PNEUMARM_TEST_LOOP_H
#define PNEUMARM_TEST_LOOP_H

#include "pneumarm.h"

#include <math.h>
#include <stdio.h>

/* The encoder's resolution, rad: 10,000 counts per revolution. */
#define RESOLUTION (6.283185307179586 / 10000.0)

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

/* The encoder's reading of `angle` (rad): rounded to the nearest count. */
static inline double encoder_reading(double angle) { return floor(angle / RESOLUTION + 0.5) * RESOLUTION; }

/* The antagonistic joint of closed_loop.c and supervised.c into *joint: two 0.3 m Festo MAS-20
 * muscles on 0.03 m pulleys, pre-contracted 0.125, P0 3 bar, supply 6 bar, J 0.05 kg m²,
 * G 2 N m, Coulomb 0.3 N m, viscous 0.05 N m s/rad. 0 on success, else 1 with msg set. */
static inline int init_test_joint(PaJoint *joint) {
  PaMuscleParams muscle;
  CHECK(pa_muscle_festo_mas20(0.3, &muscle, msg, sizeof msg));
  PaPairSide side = {muscle, 0.03, 0.125};
  PaJointParams jp = {side, side, 3.0e5, 6.0e5, 0.05, 2.0, 0.0, 0.3, 0.05};
  CHECK(pa_joint_init(joint, &jp, msg, sizeof msg));
  return 0;
}

/* Prints the supervisor's last line, "transitions N last REASON FROM -> TO at T". 0 on success,
 * else 1 with msg set. */
static inline int print_transitions(const PaSupervisor *sup) {
  PaSupervisorStatus st;
  CHECK(pa_supervisor_status(sup, &st, msg, sizeof msg));
  printf("transitions %u last %s %s -> %s at %.17g\n", st.transitions, pa_reason_name(st.last_reason),
         pa_mode_name(st.last_from), pa_mode_name(st.last_to), st.last_time);
  return 0;
}

#endif
