// The C ABI from C++ through the RAII wrappers of cesmpc.hpp: a
// controller shaped like a ros2_control one (on_configure builds and
// allocates, update runs every period and only steps), without ROS itself.
// Closes the loop on the paper's arm with the planner and the small
// integrator of ../paper_arm.h (shared with the C example) standing in for
// the hardware interface; prints the contour error and exits non-zero
// when the arm does not track.
// Build and run: crates/capi/examples/run.sh
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "cesmpc.hpp"
#include "paper_arm.h"

namespace {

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
            paper_arm_plan(static_cast<double>(i) * period, &q[2 * i], &qd[2 * i], &qdd[2 * i], spare, spare + 2);
        const CesmpcJointSamples reference{planned, 2, q.data(), qd.data(), qdd.data()};
        try {
            controller_ =
                std::make_unique<cesmpc::Controller>(cesmpc::Controller::from_toml(PAPER_ARM_RECIPE, &reference));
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
            paper_arm_plan(static_cast<double>(k + i) * period_, &wq_[2 * i], &wqd_[2 * i], &wqdd_[2 * i], &wp_[2 * i],
                 &wt_[2 * i]);
        const CesmpcWindow window{rows_, wq_.data(), wqd_.data(), wqdd_.data(), wp_.data(), wt_.data(), false};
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

}  // namespace

int main() {
    constexpr double period = 0.002, duration = 5.5;
    ContourController controller;
    if (controller.on_configure(period, duration) != CallbackReturn::SUCCESS) return 1;
    double q[2], qd[2] = {0.0, 0.0}, spare[6];
    paper_arm_plan(0.0, q, spare, spare + 2, spare + 4, spare + 4);
    q[0] += 0.03;  // the paper's initial error, rad
    q[1] -= 0.03;
    const auto steps = static_cast<std::size_t>(duration / period);
    double settled_max = 0.0;
    for (std::size_t k = 0; k < steps; k++) {
        controller.state_q[0] = q[0], controller.state_q[1] = q[1];
        controller.state_qd[0] = qd[0], controller.state_qd[1] = qd[1];
        if (controller.update(k) != ReturnType::OK) return 1;
        paper_arm_integrate(q, qd, controller.command_torque, period);
        if (static_cast<double>(k + 1) * period >= 1.0)
            settled_max = std::fmax(settled_max, paper_arm_contour_error(q));
    }
    std::printf("%s in a ros2_control-shaped C++ controller, %zu updates: settled contour error max %.3g mm\n",
                controller.name(), steps, 1e3 * settled_max);
    return settled_max < 1e-3 ? 0 : 1;
}
