// The C ABI from C++ through the RAII wrappers of cesmpc.hpp: a
// controller shaped like a ros2_control one (on_configure builds and
// allocates, update runs every period and only steps), without ROS itself.
// Closes the loop on the paper's arm with a small integrator standing in
// for the hardware interface; prints the contour error and exits non-zero
// when the arm does not track.
// Build and run: crates/capi/examples/run.sh
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "cesmpc.hpp"

namespace {

// The paper's arm (scenarios/paper-circle.toml) and the circle it follows.
constexpr double M1 = 1.0, M2 = 0.25, L1 = 0.2, L2 = 0.2, G = 9.8;
constexpr double CX = 0.2, CY = 0.2, RADIUS = 0.1, LAP = 5.0;
constexpr double PI = 3.14159265358979323846;

void inverse_kinematics(double x, double y, double *q) {
    q[1] = std::acos((x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2));
    q[0] = std::atan2(y, x) - std::atan2(L2 * std::sin(q[1]), L1 + L2 * std::cos(q[1]));
}

// The planner: q, q', q'' (central differences of the inverse kinematics),
// the desired point and the unit tangent at time t.
void plan(double t, double *q, double *qd, double *qdd, double *p, double *tangent) {
    const double h = 1e-4, w = 2.0 * PI / LAP;
    double qm[2], qp[2];
    inverse_kinematics(CX + RADIUS * std::cos(w * (t - h)), CY + RADIUS * std::sin(w * (t - h)), qm);
    inverse_kinematics(CX + RADIUS * std::cos(w * t), CY + RADIUS * std::sin(w * t), q);
    inverse_kinematics(CX + RADIUS * std::cos(w * (t + h)), CY + RADIUS * std::sin(w * (t + h)), qp);
    for (int j = 0; j < 2; j++) {
        qd[j] = (qp[j] - qm[j]) / (2.0 * h);
        qdd[j] = (qp[j] - 2.0 * q[j] + qm[j]) / (h * h);
    }
    p[0] = CX + RADIUS * std::cos(w * t);
    p[1] = CY + RADIUS * std::sin(w * t);
    tangent[0] = -std::sin(w * t);
    tangent[1] = std::cos(w * t);
}

enum class CallbackReturn { SUCCESS, FAILURE };
enum class ReturnType { OK, ERROR };

// Shaped like a ros2_control controller: the state and command interfaces
// are plain arrays here.
class ContourController {
  public:
    double state_q[2] = {0.0, 0.0}, state_qd[2] = {0.0, 0.0};  // state interfaces, rad, rad/s
    double command_torque[2] = {0.0, 0.0};                       // command interface, N m

    // Makes the controller (the dual mode designs its terminal set over
    // the planned reference here) and allocates the window: nothing is
    // allocated in update().
    CallbackReturn on_configure(double period, double duration) {
        period_ = period;
        const std::size_t planned = static_cast<std::size_t>(duration / period) + 11;
        std::vector<double> q(2 * planned), qd(2 * planned), qdd(2 * planned);
        double spare[4];
        for (std::size_t i = 0; i < planned; i++)
            plan(static_cast<double>(i) * period, &q[2 * i], &qd[2 * i], &qdd[2 * i], spare, spare + 2);
        const CesmpcJointSamples reference{planned, 2, q.data(), qd.data(), qdd.data()};
        try {
            controller_ = std::make_unique<cesmpc::Controller>(cesmpc::Controller::from_toml(
                "name = \"ces-mpc\"\nsample_period = 0.002\ntorque_limit = [10.0, 1.0]\n"
                "[arm]\nmodel = \"two-link\"\nm1 = 1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\ng = 9.8\n"
                "[controller]\nkind = \"ces-mpc\"\nhorizon = 10\nlambda = 5.0\n",
                &reference));
        } catch (const cesmpc::Error &e) {
            std::fprintf(stderr, "on_configure: %s\n", e.what());
            return CallbackReturn::FAILURE;
        }
        rows_ = controller_->window_len();
        for (auto *v : {&wq_, &wqd_, &wqdd_, &wp_, &wt_}) v->assign(2 * rows_, 0.0);
        return CallbackReturn::SUCCESS;
    }

    // One control period: the window from the planner, one step, the
    // command written. On a failed step the last command is held.
    ReturnType update(std::size_t k) {
        for (std::size_t i = 0; i < rows_; i++)
            plan(static_cast<double>(k + i) * period_, &wq_[2 * i], &wqd_[2 * i], &wqdd_[2 * i], &wp_[2 * i],
                 &wt_[2 * i]);
        const CesmpcWindow window{rows_, wq_.data(), wqd_.data(), wqdd_.data(), wp_.data(), wt_.data()};
        double torque[2];
        if (controller_->step(k, state_q, state_qd, &window, torque, &report_) != CESMPC_STATUS_OK) {
            std::fprintf(stderr, "update %zu: %s (holding the last command)\n", k, cesmpc_last_error());
            return ReturnType::ERROR;
        }
        command_torque[0] = torque[0];
        command_torque[1] = torque[1];
        return ReturnType::OK;
    }

    const char *name() const { return controller_->name(); }

  private:
    std::unique_ptr<cesmpc::Controller> controller_;
    double period_ = 0.0;
    std::size_t rows_ = 0;
    std::vector<double> wq_, wqd_, wqdd_, wp_, wt_;
    CesmpcStepReport report_{};
};

// The hardware stand-in: q'' = M(q)^-1 (tau - C(q, q') q' - G(q)),
// semi-implicit Euler at 0.1 ms.
void integrate(double *q, double *qd, const double *tau, double period) {
    for (int sub = 0; sub < 20; sub++) {
        const double c2 = std::cos(q[1]), h = L1 * L2 * M2 * std::sin(q[1]);
        const double m22 = L2 * L2 * M2, m12 = m22 + L1 * L2 * M2 * c2;
        const double m11 = m22 + 2.0 * L1 * L2 * M2 * c2 + L1 * L1 * (M1 + M2);
        const double g2 = L2 * M2 * G * std::cos(q[0] + q[1]), g1 = g2 + (M1 + M2) * L1 * G * std::cos(q[0]);
        const double b1 = tau[0] + h * qd[1] * qd[0] + h * (qd[0] + qd[1]) * qd[1] - g1;
        const double b2 = tau[1] - h * qd[0] * qd[0] - g2;
        const double det = m11 * m22 - m12 * m12, dt = period / 20.0;
        qd[0] += dt * (m22 * b1 - m12 * b2) / det;
        qd[1] += dt * (m11 * b2 - m12 * b1) / det;
        q[0] += dt * qd[0];
        q[1] += dt * qd[1];
    }
}

}  // namespace

int main() {
    constexpr double period = 0.002, duration = 5.5;
    ContourController controller;
    if (controller.on_configure(period, duration) != CallbackReturn::SUCCESS) return 1;
    double q[2], qd[2] = {0.0, 0.0}, spare[6];
    plan(0.0, q, spare, spare + 2, spare + 4, spare + 4);
    q[0] += 0.03;  // the paper's initial error, rad
    q[1] -= 0.03;
    const auto steps = static_cast<std::size_t>(duration / period);
    double settled_max = 0.0;
    for (std::size_t k = 0; k < steps; k++) {
        controller.state_q[0] = q[0], controller.state_q[1] = q[1];
        controller.state_qd[0] = qd[0], controller.state_qd[1] = qd[1];
        if (controller.update(k) != ReturnType::OK) return 1;
        integrate(q, qd, controller.command_torque, period);
        const double x = L1 * std::cos(q[0]) + L2 * std::cos(q[0] + q[1]);
        const double y = L1 * std::sin(q[0]) + L2 * std::sin(q[0] + q[1]);
        if (static_cast<double>(k + 1) * period >= 1.0)
            settled_max = std::fmax(settled_max, std::fabs(std::hypot(x - CX, y - CY) - RADIUS));
    }
    std::printf("%s in a ros2_control-shaped C++ controller, %zu updates: settled contour error max %.3g mm\n",
                controller.name(), steps, 1e3 * settled_max);
    return settled_max < 1e-3 ? 0 : 1;
}
