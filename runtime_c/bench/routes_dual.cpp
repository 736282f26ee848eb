// M0 and f as the strongest route, then df/dt from one RNEA pass on dual numbers along
// (qd, qdd) at a = f: the directional derivative of the inverse dynamics, without forming
// dtau/dq and dtau/dv. Every algorithm is instantiated here, at the bench's flags, on the
// one-joint-kind model (joint_collection.hpp).
#include "dual.hpp"  // before Pinocchio: Eigen must know the scalar where it is used

#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include "joint_collection.hpp"
#include "model_file.hpp"
#include "routes.hpp"

namespace {

constexpr int N = SMC_N;
using Vec = Eigen::Matrix<double, N, 1>;

struct DualDynamics final : DynamicsRoute {
  RZModel model;
  RZData data;
  pinocchio::ModelTpl<Dual, 0, JointCollectionRZTpl> dmodel;
  pinocchio::DataTpl<Dual, 0, JointCollectionRZTpl> ddata;
  Eigen::VectorXd f, d;
  Eigen::Matrix<Dual, N, 1> qe, ve, ae;
  explicit DualDynamics(const char* path)
      : model(load_model<RZModel>(path, N)), data(model), dmodel(model.cast<Dual>()), ddata(dmodel), f(N),
        d(N) {}
  void run(const double* q_in, const double* v_in, const double* a_in) override {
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
    for (int i = 0; i < N; ++i) d[i] = -ddata.tau[i].d;
    pinocchio::cholesky::solve(model, data, d);
  }
  const double* dfdt() const override { return d.data(); }
  double* M() override { return data.M.data(); }
};

}  // namespace

std::unique_ptr<DynamicsRoute> make_dual_dynamics(const char* model_file) {
  return std::make_unique<DualDynamics>(model_file);
}
