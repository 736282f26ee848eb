// The robot `smcgen bench` writes for its C++ sides (verify/bench.py, _write_pinocchio_model):
// gravity, then per revolute-z joint its placement in the parent, its body's inertia and its
// armature. Read by the timing harness and by the CppADCodeGen peer's generator alike, so both
// see the very model smcgen's kernels were derived from.
#pragma once

#include <pinocchio/multibody.hpp>

#include <fstream>
#include <stdexcept>
#include <string>

// `Model` a pinocchio::ModelTpl<double> of any joint collection that holds JointModelRZ.
template <class Model = pinocchio::Model>
Model load_model(const char* path, int joints) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(std::string("cannot read ") + path);
  Model model;
  double g[3];
  in >> g[0] >> g[1] >> g[2];
  model.gravity.linear(Eigen::Vector3d(g[0], g[1], g[2]));
  for (int i = 0; i < joints; ++i) {
    Eigen::Matrix3d R, I;
    Eigen::Vector3d p, c;
    double m, arm;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) in >> R(r, k);
    in >> p[0] >> p[1] >> p[2] >> m >> c[0] >> c[1] >> c[2];
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) in >> I(r, k);
    in >> arm;
    const auto id = model.addJoint(static_cast<pinocchio::JointIndex>(i),
                                   typename Model::JointCollection::JointModelRZ(),
                                   pinocchio::SE3(R, p), "j" + std::to_string(i));
    model.appendBodyToJoint(id, pinocchio::Inertia(m, c, I), pinocchio::SE3::Identity());
    model.armature[i] = arm;
  }
  if (!in) throw std::runtime_error(std::string(path) + ": fewer joints than expected");
  return model;
}
