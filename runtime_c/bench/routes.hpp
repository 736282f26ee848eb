// The Pinocchio routes the timing harness sets against the generated code. Each route family is
// its own translation unit (routes_library.cpp, routes_fixed.cpp, routes_dual.cpp), so that
// Pinocchio's template instantiations, minutes of compile each, build side by side on the
// machine's cores; bench_main.cpp itself includes no Pinocchio header. The calls cross a
// virtual function, a few nanoseconds against routes of microseconds.
#pragma once

#include <memory>

#include "smc_robot.h"

// M0 and df/dt at (q, qd, qdd) by one route: `run`, then `dfdt()` (n values) and `M()`, the
// n x n column-major inertia of which the route fills at least the upper triangle.
struct DynamicsRoute {
  virtual ~DynamicsRoute() = default;
  virtual void run(const double* q, const double* v, const double* a) = 0;
  virtual const double* dfdt() const = 0;
  virtual double* M() = 0;
};

// The generated step's law written by hand on a route: backward differences of the positions,
// the same arithmetic as the step. `save` and `restore` its own state, so that every timed
// batch starts from the state after init.
struct ControllerRoute {
  virtual ~ControllerRoute() = default;
  virtual void step(const double* q, const smc_reference& ref, double* tau) = 0;
  virtual void save() = 0;
  virtual void restore() = 0;
  virtual DynamicsRoute& dynamics() = 0;
};

// routes_library.cpp: the wheel's compiled instantiations (Eigen::VectorXd).
// crba + computeABADerivatives, as a user of Pinocchio would write it.
std::unique_ptr<DynamicsRoute> make_user_dynamics(const char* model_file);
// crba + cholesky + nonLinearEffects + computeRNEADerivatives: the strongest library route.
std::unique_ptr<DynamicsRoute> make_strong_dynamics(const char* model_file);
// The law on crba + computeABADerivatives, with pow for sig(x)^p (the user's controller).
std::unique_ptr<ControllerRoute> make_user_controller(const char* model_file);
// The law on any route, with the generated step's sqrt where beta = 1.5.
std::unique_ptr<ControllerRoute> make_strong_controller(std::unique_ptr<DynamicsRoute> dynamics);

// routes_fixed.cpp: the strongest library route instantiated here, fixed-size, at the bench's
// flags.
std::unique_ptr<DynamicsRoute> make_fixed_dynamics(const char* model_file);

// routes_dual.cpp: M0 and f as the strongest route, df/dt from one RNEA pass on dual numbers.
std::unique_ptr<DynamicsRoute> make_dual_dynamics(const char* model_file);
