// The beam finite elements against closed forms, for a cantilever of length L = 1 m clamped at
// node 0 (60 lumped-mass elements):
//  - bending f_n = (beta_n L)^2 / (2 pi L^2) sqrt(E I / (rho A)), beta_n L = 1.8751, 4.6941, 7.8548
//    (Euler-Bernoulli), in both planes of a rectangular section: to 1 % (the lumped masses and
//    rotary inertias converge as (element length)^2; measured errors are printed);
//  - torsion f = sqrt(G J / (rho I_p)) / (4 L) (Saint-Venant, no warping), rectangle and tube: 1 %;
//  - axial f = sqrt(E / rho) / (4 L): 1 %;
//  - static tip deflection P L^3 / (3 E I) to 0.5 % (cubic elements are nodally exact: 1e-9), and
//    with Timoshenko elements P L^3 / (3 E I) + P L / (kappa G A) (also exact);
//  - the same cantilever along an arbitrary direction has the same 20 lowest eigenvalues
//    (1e-8: the eigensolver's rounding on a 360-dof problem).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Eigenvalues>

#include "check.hpp"
#include "mbs/flexible/beam.hpp"

using namespace fmubif::mbs;

namespace {

const double L = 1.0;
const Material steel = Material::isotropic(2.1e11, 0.3, 7850.0);

BeamMesh cantilever(const Section& s, int n, const Vec3& dir = Vec3::UnitX(),
                    const Vec3& up = Vec3::UnitZ()) {
  BeamMesh mesh;
  mesh.add_line(mesh.add_node(Vec3::Zero()), L * dir, n, s, steel, up);
  return mesh;
}

struct Modes {
  Eigen::VectorXd f;    // Hz, ascending
  Eigen::MatrixXd phi;  // columns over the free dofs
};

Modes clamped_modes(const BeamMesh& mesh) {
  const std::vector<int> free = complement(mesh.n_dof(), node_dofs({0}));
  const Eigen::MatrixXd K = submatrix(mesh.stiffness(), free, free),
                        M = submatrix(mesh.mass(), free, free);
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(K, M);
  return {es.eigenvalues().cwiseMax(0.0).cwiseSqrt() / (2 * M_PI), es.eigenvectors()};
}

// The frequencies of the modes whose motion is mostly in one dof group (beam along x): axial ux,
// bending with deflection along y (uy, thz), along z (uz, thy), torsion thx.
enum Kind { axial, bend_y, bend_z, torsion };
std::vector<double> of_kind(const Modes& m, Kind kind) {
  static const int kind_of_dof[6] = {axial, bend_y, bend_z, torsion, bend_z, bend_y};
  std::vector<double> f;
  for (int c = 0; c < m.phi.cols(); ++c) {
    double share[4] = {0, 0, 0, 0};
    for (int i = 0; i < m.phi.rows(); ++i) share[kind_of_dof[i % 6]] += m.phi(i, c) * m.phi(i, c);
    if (std::max_element(share, share + 4) - share == kind) f.push_back(m.f(c));
  }
  return f;
}

double rel(double a, double b) { return std::fabs(a - b) / std::fabs(b); }

double tip_deflection(const BeamMesh& mesh, int dof, double P) {
  const std::vector<int> free = complement(mesh.n_dof(), node_dofs({0}));
  const Eigen::MatrixXd K = submatrix(mesh.stiffness(), free, free);
  Eigen::VectorXd f = Eigen::VectorXd::Zero(free.size());
  f(f.size() - 6 + dof) = P;
  return Eigen::LDLT<Eigen::MatrixXd>(K).solve(f)(f.size() - 6 + dof);
}

}  // namespace

int main() {
  const int n = 60;
  const Section rect = Section::rectangle(0.02, 0.03);
  const Modes m = clamped_modes(cantilever(rect, n));
  const double betaL[3] = {1.8751040687, 4.6940911330, 7.8547574382};
  for (Kind kind : {bend_y, bend_z}) {
    const double I = kind == bend_y ? rect.Iz : rect.Iy;
    const std::vector<double> f = of_kind(m, kind);
    for (int k = 0; k < 3; ++k) {
      const double exact =
          betaL[k] * betaL[k] / (2 * M_PI * L * L) * std::sqrt(steel.E * I / (steel.rho * rect.A));
      std::printf("bending %s f%d: %.4f Hz vs %.4f Hz (closed form), error %.2e\n",
                  kind == bend_y ? "y" : "z", k + 1, f[k], exact, rel(f[k], exact));
      CHECK(rel(f[k], exact) < 0.01);
    }
  }
  const double ft = std::sqrt(steel.G * rect.J / (steel.rho * rect.Ip)) / (4 * L);
  std::printf("torsion (rectangle) f1: %.3f Hz vs %.3f Hz, error %.2e\n", of_kind(m, torsion)[0],
              ft, rel(of_kind(m, torsion)[0], ft));
  CHECK(rel(of_kind(m, torsion)[0], ft) < 0.01);
  const double fa = std::sqrt(steel.E / steel.rho) / (4 * L);
  std::printf("axial f1: %.3f Hz vs %.3f Hz, error %.2e\n", of_kind(m, axial)[0], fa,
              rel(of_kind(m, axial)[0], fa));
  CHECK(rel(of_kind(m, axial)[0], fa) < 0.01);

  const Section tube = Section::tube(0.03, 0.025);
  const Modes mt = clamped_modes(cantilever(tube, n));
  const double ftt = std::sqrt(steel.G * tube.J / (steel.rho * tube.Ip)) / (4 * L);
  const double fbt = betaL[0] * betaL[0] / (2 * M_PI * L * L) *
                     std::sqrt(steel.E * tube.Iy / (steel.rho * tube.A));
  std::printf(
      "tube: torsion f1 %.3f Hz vs %.3f Hz, error %.2e; bending f1 %.4f vs %.4f Hz, error %.2e\n",
      of_kind(mt, torsion)[0], ftt, rel(of_kind(mt, torsion)[0], ftt), mt.f(0), fbt,
      rel(mt.f(0), fbt));
  CHECK(rel(of_kind(mt, torsion)[0], ftt) < 0.01);
  CHECK(rel(mt.f(0), fbt) < 0.01);

  // Rotational invariance: the same cantilever along an arbitrary direction.
  const Vec3 dir = Vec3(0.3, -0.5, 0.8).normalized(), up = Vec3(1, 0.2, 0.1);
  const Modes mr = clamped_modes(cantilever(rect, n, dir, up));
  const Modes mx = clamped_modes(cantilever(rect, n, Vec3::UnitX(), up));
  const double inv = ((mr.f - mx.f).head(20).array().abs() / mx.f.head(20).array()).maxCoeff();
  std::printf("rotated cantilever: max relative eigenfrequency difference %.2e\n", inv);
  CHECK(inv < 1e-8);

  // Static tip deflection under a tip load P.
  const double P = 1000.0;
  BeamMesh eb = cantilever(rect, 10);
  const double wz = tip_deflection(eb, 2, P), wy = tip_deflection(eb, 1, P);
  const double wz_exact = P * L * L * L / (3 * steel.E * rect.Iy),
               wy_exact = P * L * L * L / (3 * steel.E * rect.Iz);
  std::printf(
      "tip deflection (Euler-Bernoulli): z %.6e m vs %.6e m (error %.2e), y %.6e vs %.6e (error "
      "%.2e)\n",
      wz, wz_exact, rel(wz, wz_exact), wy, wy_exact, rel(wy, wy_exact));
  CHECK(rel(wz, wz_exact) < 0.005 && rel(wz, wz_exact) < 1e-9);
  CHECK(rel(wy, wy_exact) < 1e-9);
  eb.timoshenko = true;
  const double wt = tip_deflection(eb, 2, P),
               wt_exact = wz_exact + P * L / (rect.kappa * steel.G * rect.A);
  std::printf("tip deflection (Timoshenko): %.6e m vs %.6e m (error %.2e)\n", wt, wt_exact,
              rel(wt, wt_exact));
  CHECK(rel(wt, wt_exact) < 1e-9);
  return fmubif_test::report("mbs_flexible_beam");
}
