/* The CES-MPC of the paper on its two-link arm, from C: the controller is
 * made from a controller table (TOML), the user's planner computes the
 * reference window every step (a circle, by the arm's inverse kinematics),
 * and a small integrator of the arm stands in for the robot (both in
 * ../paper_arm.h, shared with the C++ example). Prints the
 * contour error; exits non-zero when a step fails or the arm does not
 * track.
 * Build and run: crates/capi/examples/run.sh */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "cesmpc.h"
#include "paper_arm.h"

static const double T = 0.002; /* sampling period, s */

int main(void) {
    /* The dual mode designs its terminal set over the joint reference it
     * will follow: the run's samples and the horizon beyond. */
    const size_t steps = (size_t)(5.5 / T), planned = steps + 11;
    double *rq = calloc(2 * planned, sizeof(double)), *rqd = calloc(2 * planned, sizeof(double));
    double *rqdd = calloc(2 * planned, sizeof(double)), spare[4];
    if (!rq || !rqd || !rqdd) return 1;
    for (size_t i = 0; i < planned; i++) paper_arm_plan((double)i * T, rq + 2 * i, rqd + 2 * i, rqdd + 2 * i, spare, spare + 2);
    CesmpcJointSamples planned_reference = {planned, 2, rq, rqd, rqdd};
    CesmpcController *controller = NULL;
    if (cesmpc_controller_from_toml(PAPER_ARM_RECIPE, &planned_reference, &controller) != CESMPC_STATUS_OK) {
        fprintf(stderr, "cannot make the controller: %s\n", cesmpc_last_error());
        return 1;
    }
    const size_t rows = cesmpc_controller_window_len(controller);
    double *wq = calloc(2 * rows, sizeof(double)), *wqd = calloc(2 * rows, sizeof(double));
    double *wqdd = calloc(2 * rows, sizeof(double)), *wp = calloc(2 * rows, sizeof(double));
    double *wt = calloc(2 * rows, sizeof(double));
    if (!wq || !wqd || !wqdd || !wp || !wt) return 1;
    CesmpcWindow window = {rows, wq, wqd, wqdd, wp, wt, false};

    double q[2], qd[2] = {0.0, 0.0}, unused[6];
    paper_arm_plan(0.0, q, unused, unused + 2, unused + 4, unused + 4);
    q[0] += 0.03; /* the paper's initial error, rad */
    q[1] -= 0.03;
    double settled_max = 0.0, settled_sq = 0.0;
    size_t settled = 0;
    int status = 0;
    for (size_t k = 0; k < steps; k++) {
        for (size_t i = 0; i < rows; i++)
            paper_arm_plan((double)(k + i) * T, wq + 2 * i, wqd + 2 * i, wqdd + 2 * i, wp + 2 * i, wt + 2 * i);
        double torque[2];
        CesmpcStepReport report;
        if (cesmpc_controller_step(controller, k, q, qd, &window, torque, &report) != CESMPC_STATUS_OK) {
            fprintf(stderr, "step %zu failed: %s\n", k, cesmpc_last_error());
            status = 1;
            break;
        }
        paper_arm_integrate(q, qd, torque, T);
        double contour = paper_arm_contour_error(q);
        if ((double)(k + 1) * T >= 1.0) {
            settled_max = fmax(settled_max, contour);
            settled_sq += contour * contour;
            settled++;
        }
    }
    if (status == 0) {
        printf("%s on the paper's arm from C, %zu steps of %.0f ms: settled contour error (t >= 1 s) "
               "RMS %.3g mm, max %.3g mm\n",
               cesmpc_controller_name(controller), steps, T * 1e3, 1e3 * sqrt(settled_sq / (double)settled),
               1e3 * settled_max);
        if (!(settled_max < 1e-3)) {
            fprintf(stderr, "the arm does not track the circle\n");
            status = 1;
        }
    }
    cesmpc_controller_free(controller);
    free(wq), free(wqd), free(wqdd), free(wp), free(wt), free(rq), free(rqd), free(rqdd);
    return status;
}
