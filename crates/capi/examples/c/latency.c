/* The step-time tails of the paper's CES-MPC from C, as `cargo xtask latency`
 * reports them: the controller of ../paper_arm.h, without and with a
 * per-step budget of QP iterations, runs 40 episodes of the circle (over
 * 1e5 steps), each from rest at its own start error (up to 0.1 rad per
 * joint, seeded); every step's wall time (CLOCK_MONOTONIC) and thread CPU
 * time (CLOCK_THREAD_CPUTIME_ID, the solver's own work without preemption)
 * is measured around cesmpc_controller_step. Prints p50 / p99 / p99.9 /
 * p99.99 / max of both, in us, the steps whose budget ran out (the
 * certified answers, qp_status 1, 3, 4 or 5) and the worst episode's contour
 * error RMS over its settled part (t >= 1 s). Exits non-zero when a step
 * fails or a torque leaves its limit.
 * Build and run: crates/capi/examples/run.sh */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cesmpc.h"
#include "paper_arm.h"

static const double T = 0.002; /* sampling period, s */
static const double TORQUE_LIMIT[2] = {10.0, 1.0}; /* N m, the recipe's */
enum { EPISODES = 40, STEPS = 2750 };             /* 5.5 s each */

static double seconds(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* "p50 / p99 / p99.9 / p99.99 / max" of n values, us: the library's
 * nearest-rank tails, as `cargo xtask latency` prints them. */
static void print_tails(const char *what, const double *v, size_t n) {
    CesmpcStepTimeTails t;
    if (cesmpc_step_time_tails(v, n, &t) != CESMPC_STATUS_OK) {
        fprintf(stderr, "cannot compute the tails: %s\n", cesmpc_last_error());
        return;
    }
    printf("  %s [us]: %.3g / %.3g / %.3g / %.3g / %.3g\n", what, 1e6 * t.p50, 1e6 * t.p99, 1e6 * t.p999,
           1e6 * t.p9999, 1e6 * t.max);
}

/* Runs the recipe over every episode; 0 on success. */
static int measure(const char *label, const char *recipe) {
    const size_t planned = STEPS + 11;
    double *rq = calloc(2 * planned, sizeof(double)), *rqd = calloc(2 * planned, sizeof(double));
    double *rqdd = calloc(2 * planned, sizeof(double)), spare[4];
    double *wall = calloc((size_t)EPISODES * STEPS, sizeof(double));
    double *cpu = calloc((size_t)EPISODES * STEPS, sizeof(double));
    if (!rq || !rqd || !rqdd || !wall || !cpu) return 1;
    for (size_t i = 0; i < planned; i++) paper_arm_plan((double)i * T, rq + 2 * i, rqd + 2 * i, rqdd + 2 * i, spare, spare + 2);
    CesmpcJointSamples planned_reference = {planned, 2, rq, rqd, rqdd};
    uint64_t seed = 0x9E3779B97F4A7C15u;
    size_t n = 0, out_of_budget = 0;
    double worst_rms = 0.0;
    int status = 0;
    for (int e = 0; e < EPISODES && status == 0; e++) {
        CesmpcController *controller = NULL;
        if (cesmpc_controller_from_toml(recipe, &planned_reference, &controller) != CESMPC_STATUS_OK) {
            fprintf(stderr, "cannot make the controller: %s\n", cesmpc_last_error());
            return 1;
        }
        const size_t rows = cesmpc_controller_window_len(controller);
        double w[5][2 * 64];
        if (rows > 64) return 1;
        CesmpcWindow window = {rows, w[0], w[1], w[2], w[3], w[4], false};
        double q[2], qd[2] = {0.0, 0.0}, unused[6];
        paper_arm_plan(0.0, q, unused, unused + 2, unused + 4, unused + 4);
        for (int j = 0; j < 2; j++) { /* a start error in [-0.1, 0.1) rad */
            seed = seed * 6364136223846793005u + 1442695040888963407u;
            q[j] += 0.2 * ((double)(seed >> 11) / 9007199254740992.0) - 0.1;
        }
        double settled_sq = 0.0;
        size_t settled = 0;
        for (size_t k = 0; k < STEPS; k++) {
            for (size_t i = 0; i < rows; i++)
                paper_arm_plan((double)(k + i) * T, w[0] + 2 * i, w[1] + 2 * i, w[2] + 2 * i, w[3] + 2 * i, w[4] + 2 * i);
            double torque[2];
            CesmpcStepReport report;
            double c0 = seconds(CLOCK_THREAD_CPUTIME_ID), w0 = seconds(CLOCK_MONOTONIC);
            CesmpcStatus s = cesmpc_controller_step(controller, k, q, qd, &window, torque, &report);
            wall[n] = seconds(CLOCK_MONOTONIC) - w0;
            cpu[n] = seconds(CLOCK_THREAD_CPUTIME_ID) - c0;
            n++;
            if (s != CESMPC_STATUS_OK) {
                fprintf(stderr, "%s: episode %d, step %zu failed: %s\n", label, e, k, cesmpc_last_error());
                status = 1;
                break;
            }
            if (fabs(torque[0]) > TORQUE_LIMIT[0] || fabs(torque[1]) > TORQUE_LIMIT[1]) {
                fprintf(stderr, "%s: episode %d, step %zu: torque beyond its limit\n", label, e, k);
                status = 1;
                break;
            }
            if (report.qp_status == 1 || report.qp_status >= 3) out_of_budget++;
            paper_arm_integrate(q, qd, torque, T);
            if ((double)(k + 1) * T >= 1.0) {
                double contour = paper_arm_contour_error(q);
                settled_sq += contour * contour;
                settled++;
            }
        }
        worst_rms = fmax(worst_rms, sqrt(settled_sq / (double)settled));
        cesmpc_controller_free(controller);
    }
    if (status == 0) {
        printf("%s: %zu steps in %d episodes, %zu out of budget (certified answers), settled contour RMS of the "
               "worst episode %.3g mm\n",
               label, n, EPISODES, out_of_budget, 1e3 * worst_rms);
        print_tails("wall p50 / p99 / p99.9 / p99.99 / max", wall, n);
        print_tails("CPU  p50 / p99 / p99.9 / p99.99 / max", cpu, n);
    }
    free(rq), free(rqd), free(rqdd), free(wall), free(cpu);
    return status;
}

int main(void) {
    char budgeted[sizeof PAPER_ARM_RECIPE + 32];
    snprintf(budgeted, sizeof budgeted, "%sbudget = 20\n", PAPER_ARM_RECIPE);
    return measure("ces-mpc", PAPER_ARM_RECIPE) || measure("ces-mpc, budget 20", budgeted);
}
