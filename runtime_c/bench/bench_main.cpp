// Side-by-side timing of the generated controller and a hand-written Pinocchio equivalent.
//
// One process, pinned to one core; the candidates run interleaved in rounds, each round a
// batch of calls over a rotating set of random states; the figure is the median over rounds
// of the per-call time. Usage: bench_main MODEL_FILE ROUNDS BATCH. MODEL_FILE (written by
// `smcgen bench`) holds the Pinocchio joint placements and inertias of the same robot.
#include <sched.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "routes.hpp"  // the Pinocchio routes, each compiled apart (routes_*.cpp)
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
using Vec = std::array<double, N>;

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
struct Candidate { std::string name; std::function<void(int)> call; std::vector<double> ns; };

__attribute__((noinline)) void count_calls(Candidate& c, int calls, int states) {
  for (int k = 0; k < calls; ++k) c.call(k % states);
}

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: bench_main MODEL_FILE ROUNDS BATCH [count NAME CALLS]\n");
    return 2;
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(1, &set);
  sched_setaffinity(0, sizeof set, &set);  // best effort: pin to one core
  const char* model_file = argv[1];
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
  const auto pc = make_user_controller(model_file);
  const auto ps = make_strong_controller(make_strong_dynamics(model_file));
  const auto pd = make_strong_controller(make_dual_dynamics(model_file));
  const auto pf = make_fixed_dynamics(model_file);
  DynamicsRoute& user_dyn = pc->dynamics();
  DynamicsRoute& strong_dyn = ps->dynamics();
  DynamicsRoute& dual_dyn = pd->dynamics();
  // Big enough for every kernel's output (fk writes 16 doubles per frame: more than N * N + N).
  double out[4096];
  // The strong route computes what ctrl_dyn computes: the largest difference over the states.
  double dfdt_diff = 0, m_diff = 0;
  for (int s = 0; s < S; ++s) {
    SMC(ctrl_dyn)(qs[s].data(), vs[s].data(), as[s].data(), out);
    strong_dyn.run(qs[s].data(), vs[s].data(), as[s].data());
    dual_dyn.run(qs[s].data(), vs[s].data(), as[s].data());
    for (int i = 0; i < N; ++i) {
      dfdt_diff = std::max(dfdt_diff, std::fabs(out[N * N + i] - strong_dyn.dfdt()[i]));
      dfdt_diff = std::max(dfdt_diff, std::fabs(out[N * N + i] - dual_dyn.dfdt()[i]));
      for (int j = i; j < N; ++j)  // the upper triangle, which every route fills
        m_diff = std::max(m_diff, std::fabs(out[i * N + j] - strong_dyn.M()[i + j * N]));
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
  double tau[N];
  volatile double sink = 0;

  // Each batch starts from the state after init (restored outside the timed region): with no
  // plant closing the loop, the switching term would otherwise wind U up into saturation.
  const smc_state st0 = st;
  for (ControllerRoute* c : {pc.get(), ps.get(), pd.get()}) c->save();
  std::vector<Candidate> cands = {
      {"smcgen_step", [&](int s) { SMC(step)(&st, qs[s].data(), nullptr, &refs[s], out); sink = sink + out[0]; }, {}},
      {"pinocchio_step", [&](int s) { pc->step(qs[s].data(), refs[s], tau); sink = sink + tau[0]; }, {}},
      {"pinocchio_strong_step", [&](int s) { ps->step(qs[s].data(), refs[s], tau); sink = sink + tau[0]; }, {}},
      {"pinocchio_dual_step", [&](int s) { pd->step(qs[s].data(), refs[s], tau); sink = sink + tau[0]; }, {}},
      {"pinocchio_dual_dyn", [&](int s) {
         dual_dyn.run(qs[s].data(), vs[s].data(), as[s].data()); sink = sink + dual_dyn.dfdt()[0]; }, {}},
      {"pinocchio_strong_dyn", [&](int s) {
         strong_dyn.run(qs[s].data(), vs[s].data(), as[s].data()); sink = sink + strong_dyn.dfdt()[0]; }, {}},
      {"pinocchio_strong_dyn_fixed", [&](int s) {
         pf->run(qs[s].data(), vs[s].data(), as[s].data()); sink = sink + pf->dfdt()[0]; }, {}},
      {"pinocchio_crba_abaderiv", [&](int s) {
         user_dyn.run(qs[s].data(), vs[s].data(), as[s].data()); sink = sink + user_dyn.dfdt()[0]; }, {}},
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
  };
  // Every kernel the folder holds, alone (the header's list): smcgen_<name>.
#define SMC_KERNEL(name, inputs, size)                                                        \
  cands.push_back({"smcgen_" #name, [&](int s) {                                              \
    SMC(name)(SMC_ARGS_##inputs(qs[s].data(), vs[s].data(), as[s].data()), out);              \
    sink = sink + out[0]; }, {}});
  SMC_KERNELS
#undef SMC_KERNEL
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
    cands.push_back({law_labels[l], [&, l](int s) {
      SMC(step)(&law_st[l], qs[s].data(), nullptr, &refs[s], out); sink = sink + out[0]; }, {}});
  if (argc == 7 && std::string(argv[4]) == "count") {
    // "empty": the loop and the call through std::function alone, subtracted from the others
    cands.push_back({"empty", [&](int s) { sink = sink + out[s & 3]; }, {}});
    for (auto& c : cands)
      if (c.name == argv[5]) {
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
      for (ControllerRoute* r : {pc.get(), ps.get(), pd.get()}) r->restore();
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
    std::printf("%s %.1f\n", c.name.c_str(), c.ns[c.ns.size() / 2]);
  }
  return sink == 12345.0;
}
