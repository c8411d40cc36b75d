#include "mbs/flexible/flexible_body.hpp"

#include "mbs/flexible/beam.hpp"
#include "mbs/flexible/craig_bampton.hpp"

namespace fmubif::mbs {

std::shared_ptr<const FlexibleModel> make_flexible_model(const BeamMesh& mesh,
                                                         const DeformationModes& modes,
                                                         double damping_ratio) {
  auto f = std::make_shared<FlexibleModel>();
  const Eigen::MatrixXd M = mesh.mass();
  const int nn = mesh.n_nodes();
  double total = 0.0;
  for (int n = 0; n < nn; ++n) {
    total += M(6 * n, 6 * n);
    f->origin += M(6 * n, 6 * n) * mesh.node(n);
  }
  f->origin /= total;
  for (int n = 0; n < nn; ++n) {
    f->m.push_back(M(6 * n, 6 * n));
    f->J.push_back(M.block<3, 3>(6 * n + 3, 6 * n + 3));
    f->shapes.s.push_back(mesh.node(n) - f->origin);
    f->shapes.Phi.push_back(modes.Phi.middleRows<3>(6 * n));
    f->shapes.Psi.push_back(modes.Phi.middleRows<3>(6 * n + 3));
  }
  f->K = modes.omega2.asDiagonal();
  f->D = (2.0 * damping_ratio * modes.omega2.cwiseSqrt()).asDiagonal();
  return f;
}

Body make_flexible_body(std::string name, std::shared_ptr<const FlexibleModel> model) {
  Body b;
  b.name = std::move(name);
  for (std::size_t n = 0; n < model->m.size(); ++n) {
    const Mat3 S = skew(model->shapes.s[n]);
    b.mass += model->m[n];
    b.inertia += model->J[n] - model->m[n] * S * S;
  }
  b.flexible = std::move(model);
  return b;
}

}  // namespace fmubif::mbs
