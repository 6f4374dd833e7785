/* The closed loop of closed_loop.c with the safety supervisor between the NPSMC controller
 * and the valves, written only against pneumarm.h. The valves start vented (0 Pa): the soft
 * start ramps both muscles to P0 in SOFT_START s while the controller waits; then the joint
 * holds 0 rad and moves to 0.3 rad; at period NAN_AT the encoder reads NaN once; at STOP_AT a
 * stop is requested and the supervisor vents the pair. tests/c_programs.rs runs the same
 * loop on the Rust core and compares every printed value.
 *
 * Prints one line per period: "k mode pressure_left pressure_right measurement", then one
 * "transitions N" line. */
#include "loop.h"

#include <math.h>
#include <stdio.h>

#define PERIOD 1e-3
#define SUBSTEPS 4
#define PERIODS 2600
#define SOFT_START 0.5
#define MOVE_START 0.6
#define MOVE_TIME 1.0
#define TARGET 0.3
#define NAN_AT 1000
#define STOP_AT 2000

int main(void) {
  PaJoint joint;
  if (init_test_joint(&joint) != 0) return 1;
  double lo, hi, b, amin, amax;
  CHECK(pa_joint_pressure_difference_range(&joint, &lo, &hi, msg, sizeof msg));
  CHECK(pa_joint_input_gain(&joint, 0.0, &b, msg, sizeof msg));
  CHECK(pa_joint_angle_limits(&joint, &amin, &amax, msg, sizeof msg));
  PaLesoParams leso = {300.0, 0.8 * b, PERIOD, 0.03, 0.0, 0.0};
  PaNpsmcParams np = {900.0, 60.0, 20.0, 20.0, leso, lo, hi};
  PaController c;
  CHECK(pa_npsmc_init(&c, &np, 0.0, msg, sizeof msg));

  PaSafetyConfig cfg;
  CHECK(pa_safety_config_default(&cfg, msg, sizeof msg));
  cfg.soft_start_time = SOFT_START;
  cfg.action = PA_SAFE_ACTION_VENT;
  PaSupervisor sup;
  CHECK(pa_supervisor_init_pma(&sup, &cfg, &joint, amin, amax, PERIOD, 0.0, 0.0, msg, sizeof msg));

  PaJointState x = {0.0, 0.0};
  double pl = 0.0, pr = 0.0; /* the plant's muscle pressures: vented */
  double h = PERIOD / SUBSTEPS, lag = h / (0.03 + h);
  for (int k = 0; k < PERIODS; k++) {
    double t = k * PERIOD, r, rd, rdd, cl, cr;
    min_jerk(t, MOVE_START, MOVE_TIME, TARGET, &r, &rd, &rdd);
    double y = encoder_reading(x.angle);
    if (k == NAN_AT) y = NAN;
    if (k == STOP_AT) CHECK(pa_supervisor_request_stop(&sup, msg, sizeof msg));
    CHECK(pa_supervisor_step(&sup, &c, r, rd, rdd, y, t, 0, &cl, &cr, msg, sizeof msg));
    for (int i = 0; i < SUBSTEPS; i++) {
      pl += (cl - pl) * lag;
      pr += (cr - pr) * lag;
      CHECK(pa_joint_step(&joint, &x, pl, pr, 0.0, h, msg, sizeof msg));
    }
    PaSupervisorStatus st;
    CHECK(pa_supervisor_status(&sup, &st, msg, sizeof msg));
    printf("%d %s %.17g %.17g %.17g\n", k, pa_mode_name(st.mode), cl, cr, y);
  }
  return print_transitions(&sup);
}
