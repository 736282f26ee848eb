// M0 and df/dt the strongest way found with Pinocchio's public API: crba, the tree-structured
// Cholesky (cholesky::decompose), nonLinearEffects and a solve for f; then df/dt =
// -M0^-1 (dtau/dq qd + dtau/dv qdd) from computeRNEADerivatives at a = f, with the same factors.
// With V = Eigen::VectorXd and the default model the calls run the wheel's compiled
// instantiations (built with the wheel's flags, routes_library.cpp); with a fixed-size V and
// the one-joint-kind model (joint_collection.hpp) they are instantiated where they are used,
// at the bench's flags (routes_fixed.cpp).
#pragma once

#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include "model_file.hpp"
#include "routes.hpp"

template <class V, class Model = pinocchio::Model>
struct StrongDynamics final : DynamicsRoute {
  using Fixed = Eigen::Matrix<double, SMC_N, 1>;
  Model model;
  typename Model::Data data;
  V q, v, a, f, d;
  explicit StrongDynamics(const char* path)
      : model(load_model<Model>(path, SMC_N)), data(model), q(SMC_N), v(SMC_N), a(SMC_N), f(SMC_N),
        d(SMC_N) {}
  void run(const double* q_in, const double* v_in, const double* a_in) override {
    q = Eigen::Map<const Fixed>(q_in);
    v = Eigen::Map<const Fixed>(v_in);
    a = Eigen::Map<const Fixed>(a_in);
    pinocchio::crba(model, data, q);
    pinocchio::cholesky::decompose(model, data);
    pinocchio::nonLinearEffects(model, data, q, v);
    f = -data.nle;
    pinocchio::cholesky::solve(model, data, f);
    pinocchio::computeRNEADerivatives(model, data, q, v, f);
    d.noalias() = -(data.dtau_dq * v);
    d.noalias() -= data.dtau_dv * a;
    pinocchio::cholesky::solve(model, data, d);
  }
  const double* dfdt() const override { return d.data(); }
  double* M() override { return data.M.data(); }
};
