// Craig-Bampton reduction of a free-free beam (rectangular steel section, 1 m, 20 elements),
// interface = the two end nodes (12 dofs):
//  - the reduced elastic eigenfrequencies lie above the full FE ones and fall towards them as
//    fixed-interface normal modes are added (Rayleigh-Ritz on nested spaces; 1e-9 slack for
//    rounding), and with every interior mode kept they equal them (1e-8);
//  - the deformation modes are mass-normalised, diagonalise K, and are M-orthogonal to the six
//    geometric rigid-body modes (1e-9): the six rigid modes have been removed;
//  - an interface that does not hold the body (one node's translations) is refused.
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "check.hpp"
#include "mbs/flexible/beam.hpp"
#include "mbs/flexible/craig_bampton.hpp"

using namespace fmubif::mbs;

int main() {
  const int ne = 20;
  BeamMesh mesh;
  const int tip =
      mesh.add_line(mesh.add_node(Vec3::Zero()), Vec3(1, 0, 0), ne, Section::rectangle(0.02, 0.03),
                    Material::isotropic(2.1e11, 0.3, 7850.0));
  const Eigen::MatrixXd K = mesh.stiffness(), M = mesh.mass();
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> full(K, M, Eigen::EigenvaluesOnly);
  const Eigen::VectorXd f_full = full.eigenvalues().tail(mesh.n_dof() - 6).cwiseSqrt();
  const std::vector<int> boundary = node_dofs({0, tip});
  const int n_interior = mesh.n_dof() - 12, nf = 4;

  Eigen::VectorXd prev;
  bool above = true, falling = true;
  for (int k = 0; k <= 40; k += 4) {
    const DeformationModes d = deformation_modes(craig_bampton(K, M, boundary, k));
    const Eigen::VectorXd f = d.omega2.head(nf).cwiseSqrt();
    const Eigen::VectorXd err = (f - f_full.head(nf)).cwiseQuotient(f_full.head(nf));
    std::printf(
        "k = %2d normal modes: eta %2d, relative errors of the first %d elastic frequencies %.2e "
        "%.2e %.2e %.2e\n",
        k, static_cast<int>(d.omega2.size()), nf, err(0), err(1), err(2), err(3));
    above = above && (err.array() > -1e-9).all();
    if (prev.size()) falling = falling && (f.array() <= prev.array() * (1 + 1e-9)).all();
    prev = f;
  }
  CHECK(above);
  CHECK(falling);

  const CraigBampton all = craig_bampton(K, M, boundary, n_interior);
  const DeformationModes d = deformation_modes(all);
  const double exact =
      ((d.omega2.cwiseSqrt() - f_full).cwiseQuotient(f_full)).cwiseAbs().maxCoeff();
  std::printf("all %d interior modes: max relative error of all %d elastic frequencies %.2e\n",
              n_interior, static_cast<int>(f_full.size()), exact);
  CHECK(exact < 1e-8);

  const DeformationModes d8 = deformation_modes(craig_bampton(K, M, boundary, 8));
  const int n_eta = static_cast<int>(d8.omega2.size());
  CHECK(n_eta == 12 - 6 + 8);
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(mesh.n_dof(), 6);  // rigid translations and rotations
  for (int n = 0; n < mesh.n_nodes(); ++n)
    for (int a = 0; a < 3; ++a) {
      R(6 * n + a, a) = 1.0;
      R.block<3, 1>(6 * n, 3 + a) = Vec3::Unit(a).cross(mesh.node(n));
      R(6 * n + 3 + a, 3 + a) = 1.0;
    }
  const double orth = (d8.Phi.transpose() * M * R).cwiseAbs().maxCoeff() /
                      (R.transpose() * M * R).diagonal().cwiseSqrt().maxCoeff();
  const double mnorm = (d8.Phi.transpose() * M * d8.Phi - Eigen::MatrixXd::Identity(n_eta, n_eta))
                           .cwiseAbs()
                           .maxCoeff();
  const Eigen::MatrixXd Kr = d8.Phi.transpose() * K * d8.Phi;
  const double kdiag =
      (Kr - Eigen::MatrixXd(d8.omega2.asDiagonal())).cwiseAbs().maxCoeff() / d8.omega2.maxCoeff();
  std::printf(
      "8 normal modes: |Phi^T M R| %.2e, |Phi^T M Phi - I| %.2e, |Phi^T K Phi - diag| %.2e, rigid "
      "omega^2 max %.2e\n",
      orth, mnorm, kdiag, d8.rigid_omega2.cwiseAbs().maxCoeff());
  CHECK(orth < 1e-9);
  CHECK(mnorm < 1e-9);
  CHECK(kdiag < 1e-9);

  bool refused = false;
  try {
    craig_bampton(K, M, {0, 1, 2}, 0);
  } catch (const std::invalid_argument&) {
    refused = true;
  }
  CHECK(refused);
  return fmubif_test::report("mbs_flexible_craig_bampton");
}
