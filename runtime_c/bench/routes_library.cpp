// The routes that run the pin wheel's compiled instantiations (Eigen::VectorXd), and the law
// written by hand on any route (routes.hpp).
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <cmath>

#include "model_file.hpp"
#include "routes.hpp"
#include "strong_dynamics.hpp"

namespace {

constexpr int N = SMC_N;
using Vec = Eigen::Matrix<double, N, 1>;

double sig_pow(double x, double a) { return std::copysign(std::pow(std::fabs(x), a), x); }

// The generated step's choice: one sqrt where beta = 1.5 makes the exponents 1.5 and 0.5.
double sig_pow_fast(double x, double a) {
  const double m = std::fabs(x);
  if (a == 1.5) return std::copysign(m * std::sqrt(m), x);
  if (a == 0.5) return std::copysign(std::sqrt(m), x);
  return std::copysign(std::pow(m, a), x);
}

// crba for M0, computeABADerivatives for df/dt = ddq/dq qd + ddq/dv qdd: the first route a user
// of Pinocchio would write, on Eigen::VectorXd, so the wheel's compiled algorithms run.
struct UserDynamics final : DynamicsRoute {
  pinocchio::Model model;
  pinocchio::Data data;
  Eigen::VectorXd q, v, a, zero, d;
  explicit UserDynamics(const char* path)
      : model(load_model(path, N)), data(model), q(N), v(N), a(N), zero(Eigen::VectorXd::Zero(N)),
        d(N) {}
  void run(const double* q_in, const double* v_in, const double* a_in) override {
    q = Eigen::Map<const Vec>(q_in);
    v = Eigen::Map<const Vec>(v_in);
    a = Eigen::Map<const Vec>(a_in);
    pinocchio::crba(model, data, q);
    pinocchio::computeABADerivatives(model, data, q, v, zero);
    d.noalias() = data.ddq_dq * v;
    d.noalias() += data.ddq_dv * a;
  }
  const double* dfdt() const override { return d.data(); }
  double* M() override { return data.M.data(); }
};

// The law on a route: the same arithmetic as the generated step (backward differences,
// positions only); `sig` is pow (the user's) or the generated step's sqrt (the strong one's).
struct Controller final : ControllerRoute {
  struct Memory { Vec q_prev, v_prev, a_prev, dp1, dp2, u; };
  std::unique_ptr<DynamicsRoute> dyn;
  double (*sig)(double, double);
  smc_gains g;
  Memory now, saved;
  Controller(std::unique_ptr<DynamicsRoute> d, double (*s)(double, double))
      : dyn(std::move(d)), sig(s) {
    SMC(default_gains)(&g);
    for (Vec* x : {&now.q_prev, &now.v_prev, &now.a_prev, &now.dp1, &now.dp2, &now.u})
      x->setZero();
    saved = now;
  }
  void step(const double* q_in, const smc_reference& ref, double* tau_out) override {
    const Eigen::Map<const Vec> q(q_in);
    const double inv_td = 1.0 / g.td;
    const Vec v = (q - now.q_prev) * inv_td;
    const Vec a = (v - now.v_prev) * inv_td;
    dyn->run(q.data(), v.data(), a.data());
    const Vec dfdt = Eigen::Map<const Vec>(dyn->dfdt());
    Vec du;
    for (int i = 0; i < N; ++i) {
      const double e = q[i] - ref.q[i], de = v[i] - ref.qd[i], dde = a[i] - ref.qdd[i];
      const double mu1 = de + g.lambda[i] * e, mu2 = dde + g.lambda[i] * de;
      const double rho = mu1 + g.phi[i] * sig(mu2, g.beta[i]);
      const double dh = (a[i] - now.a_prev[i]) * inv_td - 0.5 * (now.dp1[i] + now.dp2[i]);
      du[i] = -dfdt[i] - dh + ref.qddd[i] - g.lambda[i] * dde -
              sig(mu2, 2 - g.beta[i]) / (g.beta[i] * g.phi[i]) -
              g.k[i] * ((rho > 0) - (rho < 0));
    }
    const Vec un = now.u + g.td * du;
    Eigen::Map<Eigen::Matrix<double, N, N>> m(dyn->M());
    m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
    Eigen::Map<Vec> tau(tau_out);
    tau = (m * un).cwiseMax(-Eigen::Map<const Vec>(g.tau_max))
              .cwiseMin(Eigen::Map<const Vec>(g.tau_max));
    now.dp2 = now.dp1;
    now.dp1 = dfdt + du;
    now.q_prev = q; now.v_prev = v; now.a_prev = a; now.u = un;
  }
  void save() override { saved = now; }
  void restore() override { now = saved; }
  DynamicsRoute& dynamics() override { return *dyn; }
};

}  // namespace

std::unique_ptr<DynamicsRoute> make_user_dynamics(const char* model_file) {
  return std::make_unique<UserDynamics>(model_file);
}

std::unique_ptr<DynamicsRoute> make_strong_dynamics(const char* model_file) {
  return std::make_unique<StrongDynamics<Eigen::VectorXd>>(model_file);
}

std::unique_ptr<ControllerRoute> make_user_controller(const char* model_file) {
  return std::make_unique<Controller>(make_user_dynamics(model_file), sig_pow);
}

std::unique_ptr<ControllerRoute> make_strong_controller(std::unique_ptr<DynamicsRoute> dynamics) {
  return std::make_unique<Controller>(std::move(dynamics), sig_pow_fast);
}
