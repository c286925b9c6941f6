/* What the C and C++ examples share: the paper's two-link arm
 * (scenarios/paper-circle.toml) as the user's own planner sees it (a circle,
 * by the arm's inverse kinematics) and a small integrator of its dynamics
 * standing in for the robot. Not part of the library. */
#ifndef PAPER_ARM_H
#define PAPER_ARM_H

#include <math.h>

/* The arm: masses (kg), lengths (m), gravity (m/s^2). */
static const double PAPER_M1 = 1.0, PAPER_M2 = 0.25, PAPER_L1 = 0.2, PAPER_L2 = 0.2, PAPER_G = 9.8;
/* The path: a circle of radius PAPER_R (m) around (PAPER_CX, PAPER_CY), once in PAPER_LAP s. */
static const double PAPER_CX = 0.2, PAPER_CY = 0.2, PAPER_R = 0.1, PAPER_LAP = 5.0;

/* The controller recipe: the arm, its torque limits and the paper's CES-MPC. */
static const char PAPER_ARM_RECIPE[] =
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

static inline void paper_arm_inverse_kinematics(double x, double y, double q[2]) {
    double c2 = (x * x + y * y - PAPER_L1 * PAPER_L1 - PAPER_L2 * PAPER_L2) / (2.0 * PAPER_L1 * PAPER_L2);
    q[1] = acos(c2); /* the elbow-positive branch */
    q[0] = atan2(y, x) - atan2(PAPER_L2 * sin(q[1]), PAPER_L1 + PAPER_L2 * cos(q[1]));
}

/* The planner at time t: joint position, velocity and acceleration (central
 * differences of the inverse kinematics), the desired point and the path's
 * unit tangent. */
static inline void paper_arm_plan(double t, double q[2], double qd[2], double qdd[2], double p[2], double tangent[2]) {
    const double h = 1e-4, w = 2.0 * 3.14159265358979323846 / PAPER_LAP;
    double qm[2], qp[2];
    paper_arm_inverse_kinematics(PAPER_CX + PAPER_R * cos(w * (t - h)), PAPER_CY + PAPER_R * sin(w * (t - h)), qm);
    paper_arm_inverse_kinematics(PAPER_CX + PAPER_R * cos(w * t), PAPER_CY + PAPER_R * sin(w * t), q);
    paper_arm_inverse_kinematics(PAPER_CX + PAPER_R * cos(w * (t + h)), PAPER_CY + PAPER_R * sin(w * (t + h)), qp);
    for (int j = 0; j < 2; j++) {
        qd[j] = (qp[j] - qm[j]) / (2.0 * h);
        qdd[j] = (qp[j] - 2.0 * q[j] + qm[j]) / (h * h);
    }
    p[0] = PAPER_CX + PAPER_R * cos(w * t);
    p[1] = PAPER_CY + PAPER_R * sin(w * t);
    tangent[0] = -sin(w * t);
    tangent[1] = cos(w * t);
}

/* The robot's stand-in: tau held for one period, q'' = M(q)^-1 (tau - C(q, q') q'
 * - G(q)) by semi-implicit Euler at period / 20. */
static inline void paper_arm_integrate(double q[2], double qd[2], const double tau[2], double period) {
    const double dt = period / 20.0;
    for (int sub = 0; sub < 20; sub++) {
        double c2 = cos(q[1]), h = PAPER_L1 * PAPER_L2 * PAPER_M2 * sin(q[1]);
        double m22 = PAPER_L2 * PAPER_L2 * PAPER_M2, m12 = m22 + PAPER_L1 * PAPER_L2 * PAPER_M2 * c2;
        double m11 = m22 + 2.0 * PAPER_L1 * PAPER_L2 * PAPER_M2 * c2 + PAPER_L1 * PAPER_L1 * (PAPER_M1 + PAPER_M2);
        double g2 = PAPER_L2 * PAPER_M2 * PAPER_G * cos(q[0] + q[1]);
        double g1 = g2 + (PAPER_M1 + PAPER_M2) * PAPER_L1 * PAPER_G * cos(q[0]);
        double b1 = tau[0] - (-h * qd[1] * qd[0] - h * (qd[0] + qd[1]) * qd[1]) - g1;
        double b2 = tau[1] - (h * qd[0] * qd[0]) - g2;
        double det = m11 * m22 - m12 * m12;
        qd[0] += dt * (m22 * b1 - m12 * b2) / det;
        qd[1] += dt * (m11 * b2 - m12 * b1) / det;
        q[0] += dt * qd[0];
        q[1] += dt * qd[1];
    }
}

/* The tip's distance from the circle, m. */
static inline double paper_arm_contour_error(const double q[2]) {
    double x = PAPER_L1 * cos(q[0]) + PAPER_L2 * cos(q[0] + q[1]);
    double y = PAPER_L1 * sin(q[0]) + PAPER_L2 * sin(q[0] + q[1]);
    return fabs(hypot(x - PAPER_CX, y - PAPER_CY) - PAPER_R);
}

#endif
