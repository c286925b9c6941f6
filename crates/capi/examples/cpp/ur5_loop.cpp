// A UR5 from URDF in a C++ loop: the scenario ur5-circle built once, its
// terminal-mode CES-MPC stepped every 2 ms against the project's plant of
// the arm (the stand-in for the robot's drives). Prints the step-time
// percentiles and the synchronisation error; exits non-zero when a step
// fails or the arm does not settle on its reference.
// Build and run: crates/capi/examples/run.sh
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "cesmpc.hpp"

int main() {
    try {
        const cesmpc::Scenario scenario("scenarios/ur5-circle.toml");
        cesmpc::Controller controller = scenario.controller("ces-mpc-terminal");
        cesmpc::Plant plant = scenario.plant();
        const std::size_t n = plant.joints(), steps = scenario.steps();
        std::vector<double> q(n), qd(n), torque(n);
        std::vector<double> times;
        times.reserve(steps);
        double settled_sync = 0.0;
        CesmpcStepReport report{};
        for (std::size_t k = 0; k < steps; k++) {
            cesmpc::check(plant.measure(q.data(), qd.data()));
            const auto start = std::chrono::steady_clock::now();
            const CesmpcStatus status = controller.step(k, q.data(), qd.data(), nullptr, torque.data(), &report);
            times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
            cesmpc::check(status);
            cesmpc::check(plant.step(torque.data()));
            if (static_cast<double>(k) >= 0.5 * static_cast<double>(steps))
                settled_sync = std::max(settled_sync, report.sync_error);
        }
        CesmpcStepTimeTails tails{};
        cesmpc::check(cesmpc_step_time_tails(times.data(), times.size(), &tails));
        std::printf("%s on a %zu-joint UR5 from C++, %zu steps: step p50 %.1f us, p99 %.1f us; "
                    "synchronisation error over the second half at most %.3g rad\n",
                    controller.name(), n, steps, 1e6 * tails.p50, 1e6 * tails.p99, settled_sync);
        return settled_sync < 1e-3 ? 0 : 1;
    } catch (const cesmpc::Error &e) {
        std::fprintf(stderr, "status %d: %s\n", static_cast<int>(e.status), e.what());
        return 1;
    }
}
