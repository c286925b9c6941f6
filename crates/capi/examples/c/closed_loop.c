/* The CES-MPC of the paper on its two-link arm, from C: the controller is
 * made from a controller table (TOML), the user's planner computes the
 * reference window every step (a circle, by the arm's inverse kinematics),
 * and a small integrator of the arm stands in for the robot. Prints the
 * contour error; exits non-zero when a step fails or the arm does not
 * track.
 * Build and run: crates/capi/examples/run.sh */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "cesmpc.h"

/* The paper's arm (scenarios/paper-circle.toml). */
static const double M1 = 1.0, M2 = 0.25, L1 = 0.2, L2 = 0.2, G = 9.8;
static const double T = 0.002; /* sampling period, s */
/* The path: a circle of radius R around (CX, CY), once in PERIOD s. */
static const double CX = 0.2, CY = 0.2, R = 0.1, PERIOD = 5.0;

static void inverse_kinematics(double x, double y, double q[2]) {
    double c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2);
    q[1] = acos(c2); /* the elbow-positive branch */
    q[0] = atan2(y, x) - atan2(L2 * sin(q[1]), L1 + L2 * cos(q[1]));
}

/* The reference at time t: joint position, velocity and acceleration (by
 * central differences of the inverse kinematics), the desired point and
 * the path's unit tangent. */
static void reference(double t, double q[2], double qd[2], double qdd[2], double p[2], double tangent[2]) {
    const double h = 1e-4, w = 2.0 * M_PI / PERIOD;
    double qm[2], qp[2];
    inverse_kinematics(CX + R * cos(w * (t - h)), CY + R * sin(w * (t - h)), qm);
    inverse_kinematics(CX + R * cos(w * t), CY + R * sin(w * t), q);
    inverse_kinematics(CX + R * cos(w * (t + h)), CY + R * sin(w * (t + h)), qp);
    for (int j = 0; j < 2; j++) {
        qd[j] = (qp[j] - qm[j]) / (2.0 * h);
        qdd[j] = (qp[j] - 2.0 * q[j] + qm[j]) / (h * h);
    }
    p[0] = CX + R * cos(w * t);
    p[1] = CY + R * sin(w * t);
    tangent[0] = -sin(w * t);
    tangent[1] = cos(w * t);
}

/* q'' = M(q)^-1 (tau - C(q, q') q' - G(q)) of the two-link arm. */
static void acceleration(const double q[2], const double qd[2], const double tau[2], double qdd[2]) {
    double c2 = cos(q[1]), h = L1 * L2 * M2 * sin(q[1]);
    double m22 = L2 * L2 * M2, m12 = m22 + L1 * L2 * M2 * c2;
    double m11 = m22 + 2.0 * L1 * L2 * M2 * c2 + L1 * L1 * (M1 + M2);
    double g2 = L2 * M2 * G * cos(q[0] + q[1]), g1 = g2 + (M1 + M2) * L1 * G * cos(q[0]);
    double b1 = tau[0] - (-h * qd[1] * qd[0] - h * (qd[0] + qd[1]) * qd[1]) - g1;
    double b2 = tau[1] - (h * qd[0] * qd[0]) - g2;
    double det = m11 * m22 - m12 * m12;
    qdd[0] = (m22 * b1 - m12 * b2) / det;
    qdd[1] = (m11 * b2 - m12 * b1) / det;
}

int main(void) {
    const char *recipe =
        "name = \"ces-mpc\"\n"
        "sample_period = 0.002\n"
        "torque_limit = [10.0, 1.0]\n"
        "[arm]\n"
        "model = \"two-link\"\n"
        "m1 = 1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\ng = 9.8\n"
        "[controller]\n"
        "kind = \"ces-mpc\"\n"
        "horizon = 10\n"
        "lambda = 5.0\n";
    /* The dual mode designs its terminal set over the joint reference it
     * will follow: the run's samples and the horizon beyond. */
    const size_t steps = (size_t)(5.5 / T), planned = steps + 11;
    double *rq = calloc(2 * planned, sizeof(double)), *rqd = calloc(2 * planned, sizeof(double));
    double *rqdd = calloc(2 * planned, sizeof(double)), spare[4];
    if (!rq || !rqd || !rqdd) return 1;
    for (size_t i = 0; i < planned; i++) reference((double)i * T, rq + 2 * i, rqd + 2 * i, rqdd + 2 * i, spare, spare + 2);
    CesmpcJointSamples planned_reference = {planned, 2, rq, rqd, rqdd};
    CesmpcController *controller = NULL;
    if (cesmpc_controller_from_toml(recipe, &planned_reference, &controller) != CESMPC_STATUS_OK) {
        fprintf(stderr, "cannot make the controller: %s\n", cesmpc_last_error());
        return 1;
    }
    const size_t rows = cesmpc_controller_window_len(controller);
    double *wq = calloc(2 * rows, sizeof(double)), *wqd = calloc(2 * rows, sizeof(double));
    double *wqdd = calloc(2 * rows, sizeof(double)), *wp = calloc(2 * rows, sizeof(double));
    double *wt = calloc(2 * rows, sizeof(double));
    if (!wq || !wqd || !wqdd || !wp || !wt) return 1;
    CesmpcWindow window = {rows, wq, wqd, wqdd, wp, wt};

    double q[2], qd[2] = {0.0, 0.0}, unused[6];
    reference(0.0, q, unused, unused + 2, unused + 4, unused + 4);
    q[0] += 0.03; /* the paper's initial error, rad */
    q[1] -= 0.03;
    double settled_max = 0.0, settled_sq = 0.0;
    size_t settled = 0;
    int status = 0;
    for (size_t k = 0; k < steps; k++) {
        for (size_t i = 0; i < rows; i++)
            reference((double)(k + i) * T, wq + 2 * i, wqd + 2 * i, wqdd + 2 * i, wp + 2 * i, wt + 2 * i);
        double torque[2];
        CesmpcStepReport report;
        if (cesmpc_controller_step(controller, k, q, qd, &window, torque, &report) != CESMPC_STATUS_OK) {
            fprintf(stderr, "step %zu failed: %s\n", k, cesmpc_last_error());
            status = 1;
            break;
        }
        for (int sub = 0; sub < 20; sub++) { /* semi-implicit Euler, 0.1 ms */
            double a[2], dt = T / 20.0;
            acceleration(q, qd, torque, a);
            for (int j = 0; j < 2; j++) {
                qd[j] += dt * a[j];
                q[j] += dt * qd[j];
            }
        }
        double x = L1 * cos(q[0]) + L2 * cos(q[0] + q[1]), y = L1 * sin(q[0]) + L2 * sin(q[0] + q[1]);
        double contour = fabs(hypot(x - CX, y - CY) - R);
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
