/* A single antagonistic joint in closed loop, written only against pneumarm.h: the encoder
 * reading goes into a controller, its pressure difference through the pair's pressure split
 * and the valve's voltage conversion, and the simulated plant (valve lag here, Eq. 2 through
 * pa_joint_step) closes the loop. tests/c_programs.rs runs the same loop on the Rust core and
 * compares every printed value.
 *
 * Usage: closed_loop pid|psmc|npsmc|adrc. Prints one line per period:
 * "k measurement command voltage_left voltage_right", then one "terms" line. */
#include "loop.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PERIOD 1e-3
#define SUBSTEPS 4
#define PERIODS 2000
#define MOVE_TIME 1.0
#define TARGET 0.3

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: closed_loop pid|psmc|npsmc|adrc\n");
    return 2;
  }
  PaJoint joint;
  if (init_test_joint(&joint) != 0) return 1;
  PaValveParams vp = {6.0e5, 10.0, 0.03, 0.0};
  PaValve valve;
  CHECK(pa_valve_init(&valve, &vp, msg, sizeof msg));
  double lo, hi, b;
  CHECK(pa_joint_pressure_difference_range(&joint, &lo, &hi, msg, sizeof msg));
  CHECK(pa_joint_input_gain(&joint, 0.0, &b, msg, sizeof msg));

  /* Gains in rad/s² per rad (and so on), divided by b to give Pa of ΔP. */
  PaLesoParams leso = {300.0, 0.8 * b, PERIOD, 0.03, 0.0, 0.0};
  PaController c;
  if (strcmp(argv[1], "pid") == 0) {
    PaPidParams p = {400.0 / b, 4000.0 / b, 30.0 / b, 0.002, PERIOD, lo, hi};
    CHECK(pa_pid_init(&c, &p, 0.0, msg, sizeof msg));
  } else if (strcmp(argv[1], "psmc") == 0) {
    PaPsmcParams p = {400.0 / b, 4000.0 / b, 30.0 / b, 0.05, 1.0e5, PERIOD, lo, hi};
    CHECK(pa_psmc_init(&c, &p, 0.0, msg, sizeof msg));
  } else if (strcmp(argv[1], "npsmc") == 0) {
    PaNpsmcParams p = {900.0, 60.0, 20.0, 20.0, leso, lo, hi};
    CHECK(pa_npsmc_init(&c, &p, 0.0, msg, sizeof msg));
  } else if (strcmp(argv[1], "adrc") == 0) {
    PaAdrcParams p = {30.0, leso, lo, hi};
    CHECK(pa_adrc_init(&c, &p, 0.0, msg, sizeof msg));
  } else {
    fprintf(stderr, "closed_loop: unknown controller %s\n", argv[1]);
    return 2;
  }

  PaJointState x = {0.0, 0.0};
  double pl = 3.0e5, pr = 3.0e5; /* muscle pressures, at the bias */
  double h = PERIOD / SUBSTEPS, lag = h / (0.03 + h);
  for (int k = 0; k < PERIODS; k++) {
    double r, rd, rdd, u, sl, sr, vl, vr, tl, tr;
    min_jerk(k * PERIOD, 0.0, MOVE_TIME, TARGET, &r, &rd, &rdd);
    double y = encoder_reading(x.angle);
    CHECK(pa_controller_step(&c, r, rd, rdd, y, &u, msg, sizeof msg));
    CHECK(pa_joint_pressures(&joint, u, &sl, &sr, msg, sizeof msg));
    CHECK(pa_valve_voltage_for(&valve, sl, &vl, msg, sizeof msg));
    CHECK(pa_valve_voltage_for(&valve, sr, &vr, msg, sizeof msg));
    /* The plant: each valve turns its voltage into a set-point and lags toward it. */
    CHECK(pa_valve_pressure_for(&valve, vl, &tl, msg, sizeof msg));
    CHECK(pa_valve_pressure_for(&valve, vr, &tr, msg, sizeof msg));
    for (int i = 0; i < SUBSTEPS; i++) {
      pl += (tl - pl) * lag;
      pr += (tr - pr) * lag;
      CHECK(pa_joint_step(&joint, &x, pl, pr, 0.0, h, msg, sizeof msg));
    }
    printf("%d %.17g %.17g %.17g %.17g\n", k, y, u, vl, vr);
  }
  PaTerms t;
  CHECK(pa_controller_terms(&c, &t, msg, sizeof msg));
  printf("terms %u %.17g %.17g %.17g %.17g %.17g %.17g\n", t.present, t.proxy, t.disturbance,
         t.velocity_estimate, t.sliding, t.coupling, t.command);
  return 0;
}
