// Side-by-side timing of the generated controller and a hand-written Pinocchio equivalent.
//
// One process, pinned to one core; the candidates run interleaved in rounds, each round a
// batch of calls over a rotating set of random states; the figure is the median over rounds
// of the per-call time. Usage: bench_main MODEL_FILE ROUNDS BATCH. MODEL_FILE (written by
// `smcgen bench`) holds the Pinocchio joint placements and inertias of the same robot.
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/multibody.hpp>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "smc_robot.h"

using Clock = std::chrono::steady_clock;
constexpr int N = SMC_N;
using Vec = Eigen::Matrix<double, N, 1>;

static pinocchio::Model load_model(const char* path) {
  std::ifstream in(path);
  pinocchio::Model model;
  double g[3];
  in >> g[0] >> g[1] >> g[2];
  model.gravity.linear(Eigen::Vector3d(g[0], g[1], g[2]));
  for (int i = 0; i < N; ++i) {
    Eigen::Matrix3d R;
    Eigen::Vector3d p, c;
    Eigen::Matrix3d I;
    double m, arm;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) in >> R(r, k);
    in >> p[0] >> p[1] >> p[2] >> m >> c[0] >> c[1] >> c[2];
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) in >> I(r, k);
    in >> arm;
    const auto id = model.addJoint(static_cast<pinocchio::JointIndex>(i), pinocchio::JointModelRZ(),
                                   pinocchio::SE3(R, p), "j" + std::to_string(i));
    model.appendBodyToJoint(id, pinocchio::Inertia(m, c, I), pinocchio::SE3::Identity());
    model.armature[i] = arm;
  }
  return model;
}

static double sig_pow(double x, double a) { return std::copysign(std::pow(std::fabs(x), a), x); }

// The same law as the generated step (backward differences, positions only), written the way a
// user of Pinocchio would: crba for M, computeABADerivatives for df/dt, Eigen for the rest.
struct PinocchioController {
  pinocchio::Model model;
  pinocchio::Data data;
  smc_gains g;
  Vec q_prev, v_prev, a_prev, dp1, dp2, u;
  explicit PinocchioController(const pinocchio::Model& m) : model(m), data(m) {
    SMC(default_gains)(&g);
    q_prev.setZero(); v_prev.setZero(); a_prev.setZero(); dp1.setZero(); dp2.setZero();
    u.setZero();
  }
  void step(const Vec& q, const smc_reference& ref, Vec& tau) {
    const Vec v = (q - q_prev) / g.td;
    const Vec a = (v - v_prev) / g.td;
    pinocchio::crba(model, data, q);
    data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
    pinocchio::computeABADerivatives(model, data, q, v, Vec::Zero());
    const Vec dfdt = data.ddq_dq * v + data.ddq_dv * a;
    Vec du;
    for (int i = 0; i < N; ++i) {
      const double e = q[i] - ref.q[i], de = v[i] - ref.qd[i], dde = a[i] - ref.qdd[i];
      const double mu1 = de + g.lambda[i] * e, mu2 = dde + g.lambda[i] * de;
      const double rho = mu1 + g.phi[i] * sig_pow(mu2, g.beta[i]);
      const double dh = (a[i] - a_prev[i]) / g.td - 0.5 * (dp1[i] + dp2[i]);
      du[i] = -dfdt[i] - dh + ref.qddd[i] - g.lambda[i] * dde -
              sig_pow(mu2, 2 - g.beta[i]) / (g.beta[i] * g.phi[i]) -
              g.k[i] * ((rho > 0) - (rho < 0));
    }
    const Vec un = u + g.td * du;
    tau = (data.M * un).cwiseMax(-Eigen::Map<const Vec>(g.tau_max)).cwiseMin(Eigen::Map<const Vec>(g.tau_max));
    dp2 = dp1;
    dp1 = dfdt + du;
    q_prev = q; v_prev = v; a_prev = a; u = un;
  }
};

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: bench_main MODEL_FILE ROUNDS BATCH\n");
    return 2;
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(1, &set);
  sched_setaffinity(0, sizeof set, &set);  // best effort: pin to one core
  const pinocchio::Model model = load_model(argv[1]);
  const int rounds = std::atoi(argv[2]), batch = std::atoi(argv[3]);

  // A rotating set of states: a small periodic motion about a random posture, tracked exactly
  // by the reference, so neither controller saturates (the operating point of a hold); the
  // kernels get random velocities and accelerations.
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> uq(0.2, 1.0), uv(-1.0, 1.0);
  constexpr int S = 64;
  std::vector<Vec> qs(S), vs(S), as(S);
  std::vector<smc_reference> refs(S);
  Vec q0;
  for (int i = 0; i < N; ++i) q0[i] = uq(gen);
  for (int s = 0; s < S; ++s) {
    const double ph = 2 * M_PI * s / S;
    for (int i = 0; i < N; ++i) {
      qs[s][i] = q0[i] + 2e-5 * std::sin(ph + i);
      vs[s][i] = uv(gen); as[s][i] = 10 * uv(gen);
      refs[s].q[i] = qs[s][i];
      refs[s].qd[i] = refs[s].qdd[i] = refs[s].qddd[i] = 0;
    }
  }
  smc_gains g;
  SMC(default_gains)(&g);
  g.estimator = SMC_C(ESTIMATOR_BACKWARD);
  smc_state st;
  SMC(init)(&st, &g, qs[0].data());
  PinocchioController pc(model);
  double out[N * N + N];
  Vec tau;
  volatile double sink = 0;

  // Each batch starts from the state after init (restored outside the timed region): with no
  // plant closing the loop, the switching term would otherwise wind U up into saturation.
  const smc_state st0 = st;
  const PinocchioController pc0 = pc;
  struct Candidate { const char* name; std::function<void(int)> call; std::vector<double> ns; };
  std::vector<Candidate> cands = {
      {"smcgen_step", [&](int s) { SMC(step)(&st, qs[s].data(), nullptr, &refs[s], out); sink = sink + out[0]; }, {}},
      {"pinocchio_step", [&](int s) { pc.step(qs[s], refs[s], tau); sink = sink + tau[0]; }, {}},
      {"smcgen_ctrl_dyn", [&](int s) { SMC(ctrl_dyn)(qs[s].data(), vs[s].data(), as[s].data(), out); sink = sink + out[0]; }, {}},
      {"pinocchio_crba_abaderiv", [&](int s) {
         pinocchio::crba(pc.model, pc.data, qs[s]);
         pinocchio::computeABADerivatives(pc.model, pc.data, qs[s], vs[s], Vec::Zero());
         sink = sink + pc.data.ddq_dq(0, 0); }, {}},
      {"smcgen_M0", [&](int s) { SMC(M0)(qs[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_G0", [&](int s) { SMC(G0)(qs[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_C0qd", [&](int s) { SMC(C0qd)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_C0", [&](int s) { SMC(C0)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_dM0dt", [&](int s) { SMC(dM0dt)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_dC0dt", [&](int s) { SMC(dC0dt)(qs[s].data(), vs[s].data(), as[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_dG0dt", [&](int s) { SMC(dG0dt)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_f", [&](int s) { SMC(f)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_dfdt", [&](int s) { SMC(dfdt)(qs[s].data(), vs[s].data(), as[s].data(), out); sink = sink + out[0]; }, {}},
      {"smcgen_fk", [&](int s) { SMC(fk)(qs[s].data(), out); sink = sink + out[0]; }, {}},
  };
  for (int r = 0; r < rounds; ++r) {
    for (auto& c : cands) {
      st = st0;
      pc.q_prev = pc0.q_prev; pc.v_prev = pc0.v_prev; pc.a_prev = pc0.a_prev;
      pc.dp1 = pc0.dp1; pc.dp2 = pc0.dp2; pc.u = pc0.u;
      const auto t0 = Clock::now();
      for (int b = 0; b < batch; ++b) c.call(b % S);
      const auto t1 = Clock::now();
      c.ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / batch);
    }
  }
  int saturated = 0;
  st = st0;
  for (int b = 0; b < batch; ++b) saturated += SMC(step)(&st, qs[b % S].data(), nullptr, &refs[b % S], out) == SMC_C(SATURATED);
  std::printf("saturated_share %.3f\n", saturated / double(batch));
  for (auto& c : cands) {
    std::nth_element(c.ns.begin(), c.ns.begin() + c.ns.size() / 2, c.ns.end());
    std::printf("%s %.1f\n", c.name, c.ns[c.ns.size() / 2]);
  }
  return sink == 12345.0;
}
