#include "mbs/flexible/craig_bampton.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

#include "mbs/flexible/beam.hpp"

namespace fmubif::mbs {

CraigBampton craig_bampton(const Eigen::MatrixXd& K, const Eigen::MatrixXd& M,
                           const std::vector<int>& boundary, int normal_modes) {
  const int n = static_cast<int>(K.rows());
  const std::vector<int> interior = complement(n, boundary);
  const int nb = static_cast<int>(boundary.size()), ni = static_cast<int>(interior.size());
  if (normal_modes < 0 || normal_modes > ni)
    throw std::invalid_argument("craig_bampton: normal_modes out of range");
  const Eigen::MatrixXd Kii = submatrix(K, interior, interior);
  Eigen::LDLT<Eigen::MatrixXd> ldlt(Kii);
  if (ni > 0 && (ldlt.info() != Eigen::Success || !ldlt.isPositive() || ldlt.rcond() < 1e-14))
    throw std::invalid_argument(
        "craig_bampton: the boundary dofs do not hold the body (K_ii singular)");
  CraigBampton cb;
  cb.n_boundary = nb;
  cb.n_normal = normal_modes;
  cb.T = Eigen::MatrixXd::Zero(n, nb + normal_modes);
  const Eigen::MatrixXd constraint = -ldlt.solve(submatrix(K, interior, boundary));
  for (int j = 0; j < nb; ++j) cb.T(boundary[j], j) = 1.0;
  for (int i = 0; i < ni; ++i) cb.T.row(interior[i]).head(nb) = constraint.row(i);
  if (normal_modes > 0) {
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(Kii,
                                                                 submatrix(M, interior, interior));
    if (es.info() != Eigen::Success)
      throw std::runtime_error("craig_bampton: fixed-interface eigenproblem failed");
    for (int i = 0; i < ni; ++i)
      cb.T.row(interior[i]).tail(normal_modes) = es.eigenvectors().row(i).head(normal_modes);
  }
  cb.K = cb.T.transpose() * K * cb.T;
  cb.M = cb.T.transpose() * M * cb.T;
  return cb;
}

Eigen::VectorXd reduced_frequencies(const CraigBampton& cb) {
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(cb.K, cb.M, Eigen::EigenvaluesOnly);
  return es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
}

DeformationModes deformation_modes(const CraigBampton& cb) {
  const int n = static_cast<int>(cb.K.rows());
  if (n < 6) throw std::invalid_argument("deformation_modes: fewer than six Craig-Bampton modes");
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(cb.K, cb.M);
  if (es.info() != Eigen::Success)
    throw std::runtime_error("deformation_modes: reduced eigenproblem failed");
  const Eigen::VectorXd& w2 = es.eigenvalues();
  // Six rigid modes, well separated from the elastic ones (a mechanism or a disconnected mesh
  // would give a seventh zero eigenvalue).
  if (n > 6 && !(std::abs(w2(5)) < 1e-6 * w2(6)))
    throw std::invalid_argument(
        "deformation_modes: the body does not have exactly six rigid-body modes "
        "(eigenvalues 6, 7: " +
        std::to_string(w2(5)) + ", " + std::to_string(w2(6)) + ")");
  DeformationModes d;
  d.rigid_omega2 = w2.head(6);
  d.omega2 = w2.tail(n - 6);
  d.Phi = cb.T * es.eigenvectors().rightCols(n - 6);
  return d;
}

}  // namespace fmubif::mbs
