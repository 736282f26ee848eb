// The strongest library route with fixed-size vectors on the one-joint-kind model, so that
// Pinocchio's algorithms are instantiated here at the bench's flags rather than run from the
// wheel (strong_dynamics.hpp, joint_collection.hpp).
#include "joint_collection.hpp"
#include "strong_dynamics.hpp"

std::unique_ptr<DynamicsRoute> make_fixed_dynamics(const char* model_file) {
  return std::make_unique<StrongDynamics<Eigen::Matrix<double, SMC_N, 1>, RZModel>>(model_file);
}
