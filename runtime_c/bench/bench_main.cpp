// Side-by-side timing of the generated controller and a hand-written Pinocchio equivalent.
//
// One process, pinned to one core; the candidates run interleaved in rounds, each round a
// batch of calls over a rotating set of random states; the figure is the median over rounds
// of the per-call time. Usage: bench_main MODEL_FILE ROUNDS BATCH. MODEL_FILE (written by
// `smcgen bench`) holds the Pinocchio joint placements and inertias of the same robot.
#include "dual.hpp"  // before Pinocchio: Eigen must know the scalar where it is used

#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "model_file.hpp"
#include "smc_robot.h"

// The peers that generate code (verify/peers.py), each defined in when bench built it: the same
// M0 and df/dt as ctrl_dyn, in ctrl_dyn's layout.
#ifdef SMC_PEER_CASADI
#include "casadi_ctrl_dyn.h"
#endif
#ifdef SMC_PEER_CASADI_CSE
#include "casadi_cse_ctrl_dyn.h"
#endif
#ifdef SMC_PEER_CPPADCG
extern "C" void cppadcg_ctrl_dyn(const double* x, double* y);
#endif

using Clock = std::chrono::steady_clock;
constexpr int N = SMC_N;
using Vec = Eigen::Matrix<double, N, 1>;

// A CasADi-generated function called as CasADi's C API asks: argument and result pointers and
// a work vector (its SX code keeps its values in locals, so the vector is not read).
struct CasadiCall {
  double w[64];
  long long iw[64];
  template <class F>
  void operator()(F f, const double* q, const double* v, const double* a, double* out) {
    const double* arg[3] = {q, v, a};
    double* res[1] = {out};
    f(arg, res, iw, w, 0);
  }
};

// The harness's candidates and its count mode: `bench_main MODEL 0 0 count NAME CALLS` runs one
// candidate CALLS times inside count_calls alone, for valgrind's callgrind to count exactly
// (verify/bench.py toggles collection on this function's name).
struct Candidate { const char* name; std::function<void(int)> call; std::vector<double> ns; };

__attribute__((noinline)) void count_calls(Candidate& c, int calls, int states) {
  for (int k = 0; k < calls; ++k) c.call(k % states);
}

static double sig_pow(double x, double a) { return std::copysign(std::pow(std::fabs(x), a), x); }

// The generated step's choice: one sqrt where beta = 1.5 makes the exponents 1.5 and 0.5.
static double sig_pow_fast(double x, double a) {
  const double m = std::fabs(x);
  if (a == 1.5) return std::copysign(m * std::sqrt(m), x);
  if (a == 0.5) return std::copysign(std::sqrt(m), x);
  return std::copysign(std::pow(m, a), x);
}

// M0 and df/dt the strongest way found with Pinocchio's public API: crba, the tree-structured
// Cholesky (cholesky::decompose), nonLinearEffects and a solve for f; then df/dt =
// -M0^-1 (dtau/dq qd + dtau/dv qdd) from computeRNEADerivatives at a = f, with the same factors.
// With V = Eigen::VectorXd the calls run the wheel's compiled instantiations (built with the
// wheel's flags); with V = Vec (fixed size) they are instantiated here, at the bench's flags.
template <class V>
struct PinocchioDynamics {
  pinocchio::Model model;
  pinocchio::Data data;
  V q, v, a, f, dfdt;
  explicit PinocchioDynamics(const pinocchio::Model& m)
      : model(m), data(m), q(N), v(N), a(N), f(N), dfdt(N) {}
  void run(const double* q_in, const double* v_in, const double* a_in) {
    q = Eigen::Map<const Vec>(q_in);
    v = Eigen::Map<const Vec>(v_in);
    a = Eigen::Map<const Vec>(a_in);
    pinocchio::crba(model, data, q);
    pinocchio::cholesky::decompose(model, data);
    pinocchio::nonLinearEffects(model, data, q, v);
    f = -data.nle;
    pinocchio::cholesky::solve(model, data, f);
    pinocchio::computeRNEADerivatives(model, data, q, v, f);
    dfdt.noalias() = -(data.dtau_dq * v);
    dfdt.noalias() -= data.dtau_dv * a;
    pinocchio::cholesky::solve(model, data, dfdt);
  }
};

// The same M0 and f, then df/dt from one RNEA pass on dual numbers along (qd, qdd) at a = f:
// the directional derivative of the inverse dynamics, without forming dtau/dq and dtau/dv
// (the RNEA on the dual scalar is instantiated here, at the bench's flags).
struct PinocchioDualDynamics {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::ModelTpl<Dual> dmodel;
  pinocchio::DataTpl<Dual> ddata;
  Eigen::VectorXd f, dfdt;
  Eigen::Matrix<Dual, N, 1> qe, ve, ae;
  explicit PinocchioDualDynamics(const pinocchio::Model& m)
      : model(m), data(m), dmodel(m.cast<Dual>()), ddata(dmodel), f(N), dfdt(N) {}
  void run(const double* q_in, const double* v_in, const double* a_in) {
    const Eigen::Map<const Vec> q(q_in), v(v_in), a(a_in);
    pinocchio::crba(model, data, q);
    pinocchio::cholesky::decompose(model, data);
    pinocchio::nonLinearEffects(model, data, q, v);
    f = -data.nle;
    pinocchio::cholesky::solve(model, data, f);
    for (int i = 0; i < N; ++i) {
      qe[i] = Dual(q[i], v[i]);
      ve[i] = Dual(v[i], a[i]);
      ae[i] = Dual(f[i]);
    }
    pinocchio::rnea(dmodel, ddata, qe, ve, ae);
    for (int i = 0; i < N; ++i) dfdt[i] = -ddata.tau[i].d;
    pinocchio::cholesky::solve(model, data, dfdt);
  }
};

// The law on the strongest Pinocchio routes: the same arithmetic as the generated step.
template <class Dynamics>
struct PinocchioStrongController {
  Dynamics dyn;
  smc_gains g;
  Vec q_prev, v_prev, a_prev, dp1, dp2, u;
  explicit PinocchioStrongController(const pinocchio::Model& m) : dyn(m) {
    SMC(default_gains)(&g);
    q_prev.setZero(); v_prev.setZero(); a_prev.setZero(); dp1.setZero(); dp2.setZero();
    u.setZero();
  }
  void step(const Vec& q, const smc_reference& ref, Vec& tau) {
    const double inv_td = 1.0 / g.td;
    const Vec v = (q - q_prev) * inv_td;
    const Vec a = (v - v_prev) * inv_td;
    dyn.run(q.data(), v.data(), a.data());
    const Vec dfdt = dyn.dfdt;
    Vec du;
    for (int i = 0; i < N; ++i) {
      const double e = q[i] - ref.q[i], de = v[i] - ref.qd[i], dde = a[i] - ref.qdd[i];
      const double mu1 = de + g.lambda[i] * e, mu2 = dde + g.lambda[i] * de;
      const double rho = mu1 + g.phi[i] * sig_pow_fast(mu2, g.beta[i]);
      const double dh = (a[i] - a_prev[i]) * inv_td - 0.5 * (dp1[i] + dp2[i]);
      du[i] = -dfdt[i] - dh + ref.qddd[i] - g.lambda[i] * dde -
              sig_pow_fast(mu2, 2 - g.beta[i]) / (g.beta[i] * g.phi[i]) -
              g.k[i] * ((rho > 0) - (rho < 0));
    }
    const Vec un = u + g.td * du;
    dyn.data.M.template triangularView<Eigen::StrictlyLower>() =
        dyn.data.M.transpose().template triangularView<Eigen::StrictlyLower>();
    tau = (dyn.data.M * un).cwiseMax(-Eigen::Map<const Vec>(g.tau_max))
              .cwiseMin(Eigen::Map<const Vec>(g.tau_max));
    dp2 = dp1;
    dp1 = dfdt + du;
    q_prev = q; v_prev = v; a_prev = a; u = un;
  }
};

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
    std::fprintf(stderr, "usage: bench_main MODEL_FILE ROUNDS BATCH [count NAME CALLS]\n");
    return 2;
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(1, &set);
  sched_setaffinity(0, sizeof set, &set);  // best effort: pin to one core
  const pinocchio::Model model = load_model(argv[1], N);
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
  PinocchioStrongController<PinocchioDynamics<Eigen::VectorXd>> ps(model);
  PinocchioStrongController<PinocchioDualDynamics> pd(model);
  PinocchioDynamics<Vec> pf(model);
  // Big enough for every kernel's output (fk writes 16 doubles per frame: more than N * N + N).
  double out[4096];
  // The strong route computes what ctrl_dyn computes: the largest difference over the states.
  double dfdt_diff = 0, m_diff = 0;
  for (int s = 0; s < S; ++s) {
    SMC(ctrl_dyn)(qs[s].data(), vs[s].data(), as[s].data(), out);
    ps.dyn.run(qs[s].data(), vs[s].data(), as[s].data());
    pd.dyn.run(qs[s].data(), vs[s].data(), as[s].data());
    for (int i = 0; i < N; ++i) {
      dfdt_diff = std::max(dfdt_diff, std::fabs(out[N * N + i] - ps.dyn.dfdt[i]));
      dfdt_diff = std::max(dfdt_diff, std::fabs(out[N * N + i] - pd.dyn.dfdt[i]));
      for (int j = i; j < N; ++j)
        m_diff = std::max(m_diff, std::fabs(out[i * N + j] - ps.dyn.data.M(i, j)));
    }
  }
  // Each peer against ctrl_dyn: the largest difference relative to the largest |entry| of the
  // same output block (M0, then df/dt), over the states.
  std::vector<std::vector<double>> xs(S, std::vector<double>(3 * N));
  for (int s = 0; s < S; ++s)
    for (int i = 0; i < N; ++i) {
      xs[s][i] = qs[s][i]; xs[s][N + i] = vs[s][i]; xs[s][2 * N + i] = as[s][i];
    }
  [[maybe_unused]] CasadiCall casadi_call;
  [[maybe_unused]] auto agreement = [&](const char* name, auto&& run) {
    double worst_m = 0, worst_d = 0;
    double mine[N * N + N], theirs[N * N + N];
    for (int s = 0; s < S; ++s) {
      SMC(ctrl_dyn)(qs[s].data(), vs[s].data(), as[s].data(), mine);
      run(s, theirs);
      double scale_m = 0, scale_d = 0, dm = 0, dd = 0;
      for (int k = 0; k < N * N; ++k) {
        scale_m = std::max(scale_m, std::fabs(mine[k]));
        dm = std::max(dm, std::fabs(mine[k] - theirs[k]));
      }
      for (int k = N * N; k < N * N + N; ++k) {
        scale_d = std::max(scale_d, std::fabs(mine[k]));
        dd = std::max(dd, std::fabs(mine[k] - theirs[k]));
      }
      worst_m = std::max(worst_m, dm / scale_m);
      worst_d = std::max(worst_d, dd / scale_d);
    }
    std::printf("agreement_%s_M0 %.3e\nagreement_%s_dfdt %.3e\n", name, worst_m, name, worst_d);
  };
#ifdef SMC_PEER_CASADI
  agreement("casadi_ctrl_dyn", [&](int s, double* y) {
    casadi_call(casadi_ctrl_dyn, qs[s].data(), vs[s].data(), as[s].data(), y); });
#endif
#ifdef SMC_PEER_CASADI_CSE
  agreement("casadi_cse_ctrl_dyn", [&](int s, double* y) {
    casadi_call(casadi_cse_ctrl_dyn, qs[s].data(), vs[s].data(), as[s].data(), y); });
#endif
#ifdef SMC_PEER_CPPADCG
  agreement("cppadcg_ctrl_dyn", [&](int s, double* y) { cppadcg_ctrl_dyn(xs[s].data(), y); });
#endif
  Vec tau;
  volatile double sink = 0;

  // Each batch starts from the state after init (restored outside the timed region): with no
  // plant closing the loop, the switching term would otherwise wind U up into saturation.
  const smc_state st0 = st;
  const PinocchioController pc0 = pc;
  const auto ps0 = ps;
  const auto pd0 = pd;
  std::vector<Candidate> cands = {
      {"smcgen_step", [&](int s) { SMC(step)(&st, qs[s].data(), nullptr, &refs[s], out); sink = sink + out[0]; }, {}},
      {"pinocchio_step", [&](int s) { pc.step(qs[s], refs[s], tau); sink = sink + tau[0]; }, {}},
      {"pinocchio_strong_step", [&](int s) { ps.step(qs[s], refs[s], tau); sink = sink + tau[0]; }, {}},
      {"pinocchio_dual_step", [&](int s) { pd.step(qs[s], refs[s], tau); sink = sink + tau[0]; }, {}},
      {"pinocchio_dual_dyn", [&](int s) {
         pd.dyn.run(qs[s].data(), vs[s].data(), as[s].data()); sink = sink + pd.dyn.dfdt[0]; }, {}},
      {"pinocchio_strong_dyn", [&](int s) {
         ps.dyn.run(qs[s].data(), vs[s].data(), as[s].data()); sink = sink + ps.dyn.dfdt[0]; }, {}},
      {"pinocchio_strong_dyn_fixed", [&](int s) {
         pf.run(qs[s].data(), vs[s].data(), as[s].data()); sink = sink + pf.dfdt[0]; }, {}},
      {"smcgen_ctrl_dyn", [&](int s) { SMC(ctrl_dyn)(qs[s].data(), vs[s].data(), as[s].data(), out); sink = sink + out[0]; }, {}},
      {"pinocchio_crba_abaderiv", [&](int s) {
         pinocchio::crba(pc.model, pc.data, qs[s]);
         pinocchio::computeABADerivatives(pc.model, pc.data, qs[s], vs[s], Vec::Zero());
         sink = sink + pc.data.ddq_dq(0, 0); }, {}},
#ifdef SMC_PEER_CASADI
      {"casadi_ctrl_dyn", [&](int s) {
         casadi_call(casadi_ctrl_dyn, qs[s].data(), vs[s].data(), as[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_PEER_CASADI_CSE
      {"casadi_cse_ctrl_dyn", [&](int s) {
         casadi_call(casadi_cse_ctrl_dyn, qs[s].data(), vs[s].data(), as[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_PEER_CPPADCG
      {"cppadcg_ctrl_dyn", [&](int s) { cppadcg_ctrl_dyn(xs[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_HAS_M0
      {"smcgen_M0", [&](int s) { SMC(M0)(qs[s].data(), out); sink = sink + out[0]; }, {}},
#endif
      {"smcgen_G0", [&](int s) { SMC(G0)(qs[s].data(), out); sink = sink + out[0]; }, {}},
#ifdef SMC_HAS_C0qd
      {"smcgen_C0qd", [&](int s) { SMC(C0qd)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_HAS_C0
      {"smcgen_C0", [&](int s) { SMC(C0)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_HAS_dM0dt
      {"smcgen_dM0dt", [&](int s) { SMC(dM0dt)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_HAS_dC0dt
      {"smcgen_dC0dt", [&](int s) { SMC(dC0dt)(qs[s].data(), vs[s].data(), as[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_HAS_dG0dt
      {"smcgen_dG0dt", [&](int s) { SMC(dG0dt)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_HAS_f
      {"smcgen_f", [&](int s) { SMC(f)(qs[s].data(), vs[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_HAS_dfdt
      {"smcgen_dfdt", [&](int s) { SMC(dfdt)(qs[s].data(), vs[s].data(), as[s].data(), out); sink = sink + out[0]; }, {}},
#endif
#ifdef SMC_HAS_fk
      {"smcgen_fk", [&](int s) { SMC(fk)(qs[s].data(), out); sink = sink + out[0]; }, {}},
#endif
  };
  // The step of each law the controller holds, from its own state after init (the default
  // law's is smcgen_step above): what a firmware pays per law.
  static const char* const law_names[] = SMC_C(LAW_NAMES);
  static const int law_codes[] = SMC_C(LAW_CODES);
  std::vector<smc_state> law_st(SMC_C(LAWS)), law_st0(SMC_C(LAWS));
  std::vector<std::string> law_labels(SMC_C(LAWS));
  for (int l = 0; l < SMC_C(LAWS); ++l) {
    smc_gains gl = g;
    gl.law = law_codes[l];
    SMC(init)(&law_st0[l], &gl, qs[0].data());
    law_labels[l] = std::string("smcgen_law_") + law_names[l];
  }
  for (int l = 0; l < SMC_C(LAWS); ++l)
    cands.push_back({law_labels[l].c_str(), [&, l](int s) {
      SMC(step)(&law_st[l], qs[s].data(), nullptr, &refs[s], out); sink = sink + out[0]; }, {}});
  if (argc == 7 && std::string(argv[4]) == "count") {
    // "empty": the loop and the call through std::function alone, subtracted from the others
    cands.push_back({"empty", [&](int s) { sink = sink + out[s & 3]; }, {}});
    for (auto& c : cands)
      if (c.name == std::string(argv[5])) {
        count_calls(c, std::atoi(argv[6]), S);
        return sink == 12345.0;
      }
    std::fprintf(stderr, "bench_main: no candidate %s\n", argv[5]);
    return 2;
  }
  for (int r = 0; r < rounds; ++r) {
    for (auto& c : cands) {
      st = st0;
      law_st = law_st0;
      pc.q_prev = pc0.q_prev; pc.v_prev = pc0.v_prev; pc.a_prev = pc0.a_prev;
      pc.dp1 = pc0.dp1; pc.dp2 = pc0.dp2; pc.u = pc0.u;
      ps.q_prev = ps0.q_prev; ps.v_prev = ps0.v_prev; ps.a_prev = ps0.a_prev;
      ps.dp1 = ps0.dp1; ps.dp2 = ps0.dp2; ps.u = ps0.u;
      pd.q_prev = pd0.q_prev; pd.v_prev = pd0.v_prev; pd.a_prev = pd0.a_prev;
      pd.dp1 = pd0.dp1; pd.dp2 = pd0.dp2; pd.u = pd0.u;
      const auto t0 = Clock::now();
      for (int b = 0; b < batch; ++b) c.call(b % S);
      const auto t1 = Clock::now();
      c.ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / batch);
    }
  }
  // The step's distribution, not only its median (issue: the worst case matters to a
  // control loop): every call timed alone from the state after init, the clock's own cost
  // (the median of empty timed regions) subtracted. Also reset every `batch` calls.
  {
    std::vector<double> each, empty;
    const long calls = (long)rounds * batch;
    each.reserve(calls);
    for (int k = 0; k < 1000; ++k) {
      const auto a = Clock::now();
      const auto b = Clock::now();
      empty.push_back(std::chrono::duration<double, std::nano>(b - a).count());
    }
    std::nth_element(empty.begin(), empty.begin() + empty.size() / 2, empty.end());
    const double clock_ns = empty[empty.size() / 2];
    st = st0;
    for (long k = 0; k < calls; ++k) {
      if (k % batch == 0) st = st0;
      const int s = (int)(k % S);
      const auto a = Clock::now();
      SMC(step)(&st, qs[s].data(), nullptr, &refs[s], out);
      const auto b = Clock::now();
      sink = sink + out[0];
      each.push_back(std::chrono::duration<double, std::nano>(b - a).count() - clock_ns);
    }
    std::sort(each.begin(), each.end());
    std::printf("smcgen_step_p50 %.1f\n", each[each.size() / 2]);
    std::printf("smcgen_step_p999 %.1f\n", each[(size_t)(0.999 * (each.size() - 1))]);
    std::printf("smcgen_step_max %.1f\n", each.back());
    std::printf("clock_overhead %.1f\n", clock_ns);
  }
  int saturated = 0;
  st = st0;
  for (int b = 0; b < batch; ++b) saturated += SMC(step)(&st, qs[b % S].data(), nullptr, &refs[b % S], out) == SMC_C(SATURATED);
  std::printf("saturated_share %.3f\n", saturated / double(batch));
  std::printf("strong_route_dfdt_diff %.3e\nstrong_route_M_diff %.3e\n", dfdt_diff, m_diff);
  for (auto& c : cands) {
    std::nth_element(c.ns.begin(), c.ns.begin() + c.ns.size() / 2, c.ns.end());
    std::printf("%s %.1f\n", c.name, c.ns[c.ns.size() / 2]);
  }
  return sink == 12345.0;
}
