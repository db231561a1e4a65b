// A consumer of the installed armpc: designs the controller of a first-order plant, prints its
// first move (unconstrained and rate-limited), reads a model file, makes a DDS QoS, so that the
// headers and all four libraries are used from the installed tree.
//   armpc_consumer A B N2 LAMBDA R DU_MAX MODEL_FILE
// plant y(k) = A y(k-1) + B u(k-1); controller N2, M = 1, move weight LAMBDA; setpoint R.
#include <armpc/config/model_config.hpp>
#include <armpc/core/control/loop_controller.hpp>
#include <armpc/core/model/transfer_function.hpp>
#include <armpc/dds/qos.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <limits>

namespace {

double first_move(const armpc::ArmarkovModel& model, int n2, double lambda, double r, double du_max) {
  armpc::LoopDesign design;
  design.model = model;
  armpc::ControllerTuning tuning;
  tuning.id = "consumer";
  tuning.prediction_horizon = n2;
  tuning.control_horizon = 1;
  tuning.move_weight = armpc::Vector::Constant(1, lambda);
  design.controllers = {tuning};
  design.limits = armpc::MoveLimits::unlimited(1);
  design.limits.du_min(0) = -du_max;
  design.limits.du_max(0) = du_max;
  armpc::LoopController loop(design);
  const armpc::Vector zero = armpc::Vector::Zero(1);
  loop.reset(zero, zero);
  return loop.step(zero, zero, armpc::Vector::Constant(1, r), 0.0).du(0);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 8) {
    std::fprintf(stderr, "usage: armpc_consumer A B N2 LAMBDA R DU_MAX MODEL_FILE\n");
    return 2;
  }
  try {
    const double a = std::atof(argv[1]), b = std::atof(argv[2]), lambda = std::atof(argv[4]);
    const double r = std::atof(argv[5]), du_max = std::atof(argv[6]);
    const int n2 = std::atoi(argv[3]);
    armpc::TransferMatrix plant{1, 1, {armpc::DiscreteTransferFunction{{0.0, b}, {1.0, -a}, 0}}};
    const armpc::ArmarkovModel model = armpc::armarkov_from_transfer_matrix(plant, 1, 1);
    std::printf("move %.17g\n", first_move(model, n2, lambda, r, std::numeric_limits<double>::infinity()));
    std::printf("limited move %.17g\n", first_move(model, n2, lambda, r, du_max));
    const armpc::config::ModelFile file = armpc::config::read_model_file(argv[7]);
    std::printf("model file mu %d n %d\n", file.model.mu(), file.model.n());
    armpc::dds::Qos qos = armpc::dds::measurement_qos(std::chrono::seconds(1));
    std::printf("measurement qos %s\n", qos.get() ? "made" : "missing");
    std::printf("idl %s\n", ARMPC_IDL_FILE);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "armpc_consumer: %s\n", e.what());
    return 1;
  }
  return 0;
}
