// Helpers of the runtime and client integration tests: the test loops and armpc-service on them,
// with the support library's child processes (ended by their PID), temporary directories and
// waiting for conditions.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "../../support/process.hpp"
#include "../../support/temp_dir.hpp"
#include "../../support/waiting.hpp"

namespace armpc::testing {

#ifdef ARMPC_SERVICE_EXE
// armpc-service on the loops file `loops_yaml` (written to dir/loops.yaml), publishing Status
// every `status_period_ms`, its output in dir/service.log.
inline ChildProcess start_service(const TempDir& dir, const std::string& loops_yaml, int status_period_ms = 200) {
  return ChildProcess({ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", loops_yaml), "--status-period-ms",
                       std::to_string(status_period_ms)},
                      dir.file("service.log"));
}
#endif

// The thesis SISO example (8.78): 1/((s+1)(3s+1)(5s+1)), Ts = 1, ZOH, as a loop's model: mu 10
// Markov blocks and an ARX residual of order `n` (a number, or auto: the plant's order).
inline std::string thesis_siso_model_yaml(const std::string& n) {
  return "\n    model:\n      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n      mu: 10\n      n: " + n +
         "\n";
}
// The thesis example with n auto, and two controllers.
inline const std::string siso_model_yaml = thesis_siso_model_yaml("auto");
inline const char* siso_controllers_yaml = R"(
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}
)";

// The Wood-Berry column (2x2, Ts = 1, ZOH; DC gains 12.8, -18.9 / 6.6, -19.4) as a loop's model.
inline const char* wood_berry_model_yaml = R"(
    model:
      transfer_function:
        - - {num_s: [12.8], den_s: [16.7, 1], delay: 1}
          - {num_s: [-18.9], den_s: [21.0, 1], delay: 3}
        - - {num_s: [6.6], den_s: [10.9, 1], delay: 7}
          - {num_s: [-19.4], den_s: [14.4, 1], delay: 3}
      mu: 26
      n: auto
)";

// A loops file with the SISO loop `id` (and more text appended to the loop mapping).
inline std::string siso_loops_yaml(const std::string& id, const std::string& extra = "") {
  return std::string("loops:\n  - loop_id: ") + id + "\n    sample_time: 1.0\n" + siso_model_yaml +
         siso_controllers_yaml +
         "    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}\n"
         "    certification: {require: false}\n" +
         extra;
}

}  // namespace armpc::testing
