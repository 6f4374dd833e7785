/* A motor joint's closed loop through the C API's motor supervisor, written only against
 * pneumarm.h: a PID commands the armature voltage, the supervisor slew-limits it, and the
 * plant (integrated here, not by the library) is a geared DC motor against a spring load,
 *   J q'' = N kt (V - N kt q') / R - B q' - K q,
 * by semi-implicit Euler in SUBSTEPS sub-steps. The joint moves from 0 to TARGET rad; at
 * NAN_AT the encoder reads NaN once; at STOP_AT a stop is requested and the voltage ramps to
 * 0 V. tests/c_programs.rs runs the same loop on the Rust core and compares every value.
 *
 * Prints one line per period: "k mode voltage measurement", then one "transitions N" line. */
#include "loop.h"

#include <math.h>
#include <stdio.h>

#define PERIOD 1e-3
#define SUBSTEPS 4
#define PERIODS 1500
#define TARGET 0.5
#define NAN_AT 600
#define STOP_AT 1200
#define VOLTAGE_LIMIT 24.0
#define SLEW 2.0e4 /* V/s: 20 V a period */
#define GEAR 50.0
#define KT 0.03
#define RESISTANCE 2.0
#define INERTIA 0.05
#define DAMPING 0.05
#define SPRING 1.0 /* K, N m/rad */

int main(void) {
  PaPidParams pp = {200.0, 200.0, 8.0, 2e-3, PERIOD, -VOLTAGE_LIMIT, VOLTAGE_LIMIT};
  PaController c;
  CHECK(pa_pid_init(&c, &pp, 0.0, msg, sizeof msg));
  PaSafetyConfig cfg;
  CHECK(pa_safety_config_default(&cfg, msg, sizeof msg));
  cfg.voltage_slew_rate = SLEW;
  PaSupervisor sup;
  CHECK(pa_supervisor_init_motor(&sup, &cfg, VOLTAGE_LIMIT, -2.0, 2.0, PERIOD, msg, sizeof msg));
  double l, r;
  if (pa_supervisor_step(&sup, &c, 0.0, 0.0, 0.0, 0.0, 0.0, 0, &l, &r, msg, sizeof msg) != PA_ERR_NOT_INITIALISED) {
    fprintf(stderr, "a motor's supervisor stepped as a pair's\n");
    return 1;
  }

  double q = 0.0, w = 0.0, h = PERIOD / SUBSTEPS, nk = GEAR * KT;
  for (int k = 0; k < PERIODS; k++) {
    double t = k * PERIOD, v;
    double y = encoder_reading(q);
    if (k == NAN_AT) y = NAN;
    if (k == STOP_AT) CHECK(pa_supervisor_request_stop(&sup, msg, sizeof msg));
    CHECK(pa_supervisor_step_motor(&sup, &c, TARGET, 0.0, 0.0, y, t, 0, &v, msg, sizeof msg));
    for (int i = 0; i < SUBSTEPS; i++) {
      double torque = nk * (v - nk * w) / RESISTANCE - DAMPING * w - SPRING * q;
      w += h * torque / INERTIA;
      q += h * w;
    }
    PaSupervisorStatus st;
    CHECK(pa_supervisor_status(&sup, &st, msg, sizeof msg));
    if (st.actuator != PA_ACTUATOR_MOTOR || st.command != v || st.pressure_left != 0.0) {
      fprintf(stderr, "period %d: status %u %g %g\n", k, st.actuator, st.command, st.pressure_left);
      return 1;
    }
    printf("%d %s %.17g %.17g %.17g\n", k, pa_mode_name(st.mode), v, y, q);
  }
  return print_transitions(&sup);
}
