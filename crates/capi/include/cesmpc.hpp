// C++ RAII wrappers of the C ABI (cesmpc.h): each handle is owned by one
// object, moved and never copied; failures while making them throw
// cesmpc::Error, a step returns its status (no exception, no allocation).
// Header-only; written by hand, not generated.
#ifndef CESMPC_HPP
#define CESMPC_HPP

#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>

#include "cesmpc.h"

namespace cesmpc {

// A failed call of the C API, with its status and message.
class Error : public std::runtime_error {
  public:
    Error(CesmpcStatus status, const char *message) : std::runtime_error(message), status(status) {}
    CesmpcStatus status;
};

inline void check(CesmpcStatus status) {
    if (status != CESMPC_STATUS_OK) throw Error(status, cesmpc_last_error());
}

class Scenario;

// One controller handle.
class Controller {
  public:
    // From a controller recipe in TOML (docs/embedding.md).
    static Controller from_toml(const std::string &recipe, const CesmpcJointSamples *reference = nullptr) {
        CesmpcController *handle = nullptr;
        check(cesmpc_controller_from_toml(recipe.c_str(), reference, &handle));
        return Controller(handle);
    }
    // The controller `name` of the scenario file at `path`.
    static Controller from_scenario(const std::string &path, const std::string &name) {
        CesmpcController *handle = nullptr;
        check(cesmpc_controller_from_scenario(path.c_str(), name.c_str(), &handle));
        return Controller(handle);
    }
    std::size_t joints() const { return cesmpc_controller_joints(handle_.get()); }
    std::size_t task_dimension() const { return cesmpc_controller_task_dimension(handle_.get()); }
    std::size_t window_len() const { return cesmpc_controller_window_len(handle_.get()); }
    const char *name() const { return cesmpc_controller_name(handle_.get()); }
    // One step (window null: the controller's own reference).
    CesmpcStatus step(std::size_t k, const double *q, const double *qd, const CesmpcWindow *window, double *torque,
                      CesmpcStepReport *report = nullptr) noexcept {
        return cesmpc_controller_step(handle_.get(), k, q, qd, window, torque, report);
    }

  private:
    friend class Scenario;
    explicit Controller(CesmpcController *handle) : handle_(handle, &cesmpc_controller_free) {}
    std::unique_ptr<CesmpcController, decltype(&cesmpc_controller_free)> handle_;
};

// The project's simulation of a scenario's arm, standing in for the robot.
class Plant {
  public:
    std::size_t joints() const { return cesmpc_plant_joints(handle_.get()); }
    CesmpcStatus state(double *q, double *qd) noexcept { return cesmpc_plant_state(handle_.get(), q, qd); }
    CesmpcStatus measure(double *q, double *qd) noexcept { return cesmpc_plant_measure(handle_.get(), q, qd); }
    CesmpcStatus step(const double *torque, double *applied = nullptr) noexcept {
        return cesmpc_plant_step(handle_.get(), torque, applied);
    }

  private:
    friend class Scenario;
    explicit Plant(CesmpcPlant *handle) : handle_(handle, &cesmpc_plant_free) {}
    std::unique_ptr<CesmpcPlant, decltype(&cesmpc_plant_free)> handle_;
};

// A scenario file, built once: its controllers and plants.
class Scenario {
  public:
    explicit Scenario(const std::string &path) : handle_(nullptr, &cesmpc_scenario_free) {
        CesmpcScenario *handle = nullptr;
        check(cesmpc_scenario_load(path.c_str(), &handle));
        handle_.reset(handle);
    }
    Controller controller(const std::string &name) const {
        CesmpcController *handle = nullptr;
        check(cesmpc_scenario_controller(handle_.get(), name.c_str(), &handle));
        return Controller(handle);
    }
    Plant plant() const {
        CesmpcPlant *handle = nullptr;
        check(cesmpc_scenario_plant(handle_.get(), &handle));
        return Plant(handle);
    }
    std::size_t steps() const { return cesmpc_scenario_steps(handle_.get()); }

  private:
    std::unique_ptr<CesmpcScenario, decltype(&cesmpc_scenario_free)> handle_;
};

}  // namespace cesmpc

#endif
