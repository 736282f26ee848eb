// M0 positive definite along random states (Eigen LLT), and the Eigen wrapper against the C API.
#include <Eigen/Cholesky>
#include <cmath>
#include <cstdio>
#include <random>

#include "smc_robot.h"
#define SMC_STR_(x) #x
#define SMC_STR(x) SMC_STR_(x)
#include SMC_STR(SMC_ROBOT.hpp)

namespace r = SMC_ROBOT;

int main() {
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  int failures = 0;
  for (int t = 0; t < 2000; ++t) {
    r::Vector q, qd;
    for (int i = 0; i < r::N; ++i) {
      q[i] = u(gen);
      qd[i] = u(gen);
    }
    r::Matrix M;
    r::M0(q, M);
    Eigen::LLT<r::Matrix> llt(M);
    if (llt.info() != Eigen::Success) ++failures;
    if ((M - M.transpose()).norm() > 1e-12 * M.norm()) ++failures;
    smc_real raw[SMC_N * SMC_N];
    SMC(M0)(q.data(), raw);
    if ((Eigen::Map<r::Matrix>(raw) - M).norm() != 0.0) ++failures;
    r::Vector f, fc;
    r::f(q, qd, f);
    SMC(f)(q.data(), qd.data(), fc.data());
    if ((f - fc).norm() != 0.0) ++failures;
    // f solves M f = -(C qd + G): check through Eigen's factorisation.
    r::Vector G, cqd;
    r::G0(q, G);
    r::C0qd(q, qd, cqd);
    const r::Vector fe = llt.solve(-(cqd + G));
    if ((fe - f).norm() > 1e-9 * (1.0 + f.norm())) ++failures;
  }
  if (failures) {
    std::fprintf(stderr, "%d Eigen check(s) failed\n", failures);
    return 1;
  }
  std::printf("M0 positive definite and symmetric at 2000 states; wrapper == C API\n");
  return 0;
}
