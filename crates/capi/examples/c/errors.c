/* Every error path of the C ABI, from C: a status and a message, never a
 * crash. Exits non-zero when one is not as documented.
 * Build and run: crates/capi/examples/run.sh */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cesmpc.h"

static int failures = 0;

static void expect(const char *what, CesmpcStatus got, CesmpcStatus want, const char *needle) {
    const char *message = cesmpc_last_error();
    int ok = got == want && (needle == NULL || strstr(message, needle) != NULL);
    printf("%-4s %-42s status %d, \"%s\"\n", ok ? "ok" : "FAIL", what, (int)got, got == CESMPC_STATUS_OK ? "" : message);
    failures += !ok;
}

int main(void) {
    CesmpcController *c = NULL;
    expect("a scenario file that does not exist", cesmpc_controller_from_scenario("no-such.toml", "ces-mpc", &c),
           CESMPC_STATUS_INVALID_CONFIGURATION, "no-such.toml");
    expect("an unknown controller", cesmpc_controller_from_scenario("scenarios/paper-circle.toml", "nope", &c),
           CESMPC_STATUS_INVALID_CONFIGURATION, "nope");
    expect("a value out of range (names the field)",
           cesmpc_controller_from_toml("torque_limit = 10.0\n[arm]\nmodel = \"two-link\"\nm1 = -1.0\nm2 = 0.25\n"
                                       "l1 = 0.2\nl2 = 0.2\ng = 9.8\n[controller]\nkind = \"ctc\"\nkp = 1\nkd = 1\n",
                                       NULL, &c),
           CESMPC_STATUS_INVALID_CONFIGURATION, "arm.m1");
    double rows3[9] = {0.5, 1.0, 0.0, 0.5, 1.0, 0.0, 0.5, 1.0, 0.0};
    CesmpcJointSamples three_joints = {3, 3, rows3, rows3, rows3}; /* the arm has 2 */
    expect("a reference of the wrong length",
           cesmpc_controller_from_toml("torque_limit = [10.0, 1.0]\n[arm]\nmodel = \"two-link\"\nm1 = 1.0\n"
                                       "m2 = 0.25\nl1 = 0.2\nl2 = 0.2\ng = 9.8\n[controller]\nkind = \"ces-mpc\"\n",
                                       &three_joints, &c),
           CESMPC_STATUS_INVALID_CONFIGURATION, "reference.q");
    expect("a null out pointer", cesmpc_controller_from_scenario("scenarios/paper-circle.toml", "ctc", NULL),
           CESMPC_STATUS_INVALID_ARGUMENT, "out");
    expect("a forced panic", cesmpc_test_panic(), CESMPC_STATUS_PANIC, "panic");

    expect("a controller of a scenario", cesmpc_controller_from_scenario("scenarios/paper-circle.toml", "ctc", &c),
           CESMPC_STATUS_OK, NULL);
    if (c == NULL) return 1;
    double q[2] = {0.5, 1.0}, qd[2] = {0.0, 0.0}, torque[2] = {7.0, 7.0};
    expect("a step", cesmpc_controller_step(c, 0, q, qd, NULL, torque, NULL), CESMPC_STATUS_OK, NULL);
    double written = torque[0];
    double nan_q[2] = {NAN, 1.0};
    expect("a NaN reading", cesmpc_controller_step(c, 1, nan_q, qd, NULL, torque, NULL), CESMPC_STATUS_INVALID_INPUT,
           NULL);
    expect("a sample past the reference", cesmpc_controller_step(c, 1000000, q, qd, NULL, torque, NULL),
           CESMPC_STATUS_INVALID_INPUT, "past");
    double row[2] = {0.0, 0.0};
    CesmpcWindow empty = {0, row, row, row, row, row, false};
    expect("a window without samples", cesmpc_controller_step(c, 1, q, qd, &empty, torque, NULL),
           CESMPC_STATUS_INVALID_INPUT, "window");
    CesmpcWindow no_tangent = {1, row, row, row, row, NULL, false};
    expect("a window with a null array", cesmpc_controller_step(c, 1, q, qd, &no_tangent, torque, NULL),
           CESMPC_STATUS_INVALID_ARGUMENT, "window.tangent");
    expect("a null torque", cesmpc_controller_step(c, 1, q, qd, NULL, NULL, NULL), CESMPC_STATUS_INVALID_ARGUMENT,
           "torque");
    expect("a null handle", cesmpc_controller_step(NULL, 1, q, qd, NULL, torque, NULL), CESMPC_STATUS_INVALID_ARGUMENT,
           "controller");
    if (torque[0] != written) {
        printf("FAIL a refused step wrote the torque\n");
        failures++;
    }
    cesmpc_controller_free(c);
    cesmpc_controller_free(NULL);

    CesmpcController *mpc = NULL;
    expect("a predictive controller of a scenario",
           cesmpc_controller_from_scenario("scenarios/paper-circle.toml", "ces-mpc", &mpc), CESMPC_STATUS_OK, NULL);
    if (mpc == NULL) return 1;
    double unit[2] = {1.0, 0.0};
    CesmpcWindow one_row = {1, q, row, row, row, unit, false};
    expect("a window shorter than window_len", cesmpc_controller_step(mpc, 0, q, qd, &one_row, torque, NULL),
           CESMPC_STATUS_INVALID_INPUT, "too short");
    one_row.hold_last = true;
    expect("the same window with hold_last", cesmpc_controller_step(mpc, 0, q, qd, &one_row, torque, NULL),
           CESMPC_STATUS_OK, NULL);
    cesmpc_controller_free(mpc);
    printf("cesmpc %s: %d of the error paths not as documented\n", cesmpc_version(), failures);
    return failures != 0;
}
