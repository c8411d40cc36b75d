// Every joint's constraint Jacobian against central differences of its constraint function, and
// its gamma against central differences of Jacobian times velocity, at random (not assembled)
// configurations and velocities; the same for the natural coordinates and the driver (whose
// explicit time derivatives are checked too); the mass matrix is symmetric positive definite.
#include <cstdio>
#include <random>

#include "check.hpp"
#include "mbs/coordinates.hpp"
#include "mbs/joints.hpp"
#include "mbs/system.hpp"

using namespace fmubif::mbs;

namespace {

std::mt19937 rng(42);
double uni() { return std::uniform_real_distribution<double>(-1.0, 1.0)(rng); }
Vec3 rand3() { return Vec3(uni(), uni(), uni()); }
Frame rand_frame() {
  Frame f;
  f.origin = rand3();
  f.axes = Eigen::Quaterniond(Vec4(rand3().homogeneous() + Vec4(1, 0, 0, 0)).normalized())
               .toRotationMatrix();
  return f;
}

void randomise(System& s) {
  s.assemble_initial_guess();
  for (int i = 0; i < s.n_coordinates(); ++i) {
    s.q()(i) = uni();
    s.qd()(i) = uni();
  }
  for (int b = 0; b < s.n_bodies(); ++b)
    s.q().segment<4>(7 * b + 3) = s.q().segment<4>(7 * b + 3).normalized() * 1.1;
  s.set_time(0.3);
}

// Returns max error of Jacobian and gamma, relative to the size of the quantities.
void check_system(System& s, const char* label) {
  randomise(s);
  MatrixXd J;
  VectorXd gamma, nu;
  s.constraint_jacobian(J);
  s.constraint_gamma(gamma);
  s.constraint_nu(nu);
  const VectorXd q0 = s.q(), qd = s.qd();
  const double eps = 1e-6;
  MatrixXd Jfd(J.rows(), J.cols());
  VectorXd fp, fm;
  for (int j = 0; j < s.n_coordinates(); ++j) {
    s.q() = q0;
    s.q()(j) += eps;
    s.constraint_values(fp);
    s.q()(j) -= 2 * eps;
    s.constraint_values(fm);
    Jfd.col(j) = (fp - fm) / (2 * eps);
  }
  // h = d(Phi_q qd)/dq qd: directional difference of Phi_q qd along qd.
  MatrixXd Jp, Jm;
  s.q() = q0 + eps * qd;
  s.constraint_jacobian(Jp);
  s.q() = q0 - eps * qd;
  s.constraint_jacobian(Jm);
  const VectorXd hfd = (Jp - Jm) * qd / (2 * eps);
  // explicit time derivative: -nu = Phi_t
  s.q() = q0;
  s.set_time(0.3 + eps);
  s.constraint_values(fp);
  s.set_time(0.3 - eps);
  s.constraint_values(fm);
  s.set_time(0.3);
  const VectorXd Phi_t = (fp - fm) / (2 * eps);
  const double ej = (J - Jfd).cwiseAbs().maxCoeff() / std::max(1.0, J.cwiseAbs().maxCoeff());
  // gamma = -h - Phi_tt; Phi_tt of the drivers here is the constant motion.f2, checked by
  // hand below.
  const double eg = (gamma + hfd).cwiseAbs().maxCoeff() / std::max(1.0, hfd.cwiseAbs().maxCoeff());
  const double et = (nu + Phi_t).cwiseAbs().maxCoeff();
  std::printf("%-28s rows %2d  |Phi_q - FD| %.2e  |gamma - FD| %.2e  |Phi_t - FD| %.2e\n", label,
              static_cast<int>(J.rows()), ej, eg, et);
  CHECK(ej < 1e-8);
  CHECK(eg < 1e-7);
  CHECK(et < 1e-8);
}

template <class MakeJoint>
void check_joint(const char* label, MakeJoint make) {
  for (int variant = 0; variant < 2; ++variant) {  // body-body and body-ground
    System s;
    Body b;
    b.mass = 1.0;
    b.inertia = Vec3(1, 2, 3).asDiagonal();
    const int i = s.add_body(b), j = s.add_body(b);
    s.add_constraint(make(variant == 0 ? i : ground, j));
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s%s", label, variant == 0 ? "" : " (to ground)");
    check_system(s, buf);
  }
}

// A coordinate wrapped as a constraint (the driver) tests the coordinate's derivatives too.
template <class MakeCoordinate>
void check_coordinate(const char* label, MakeCoordinate make) {
  check_joint(label, [&](int i, int j) {
    return std::make_unique<Driver>(label, make(i, j), Motion{0.2, 0.7, 0.0});
  });
}

}  // namespace

int main() {
  const Frame fi = rand_frame(), fj = rand_frame();
  const Vec3 si = rand3(), sj = rand3(), ai = rand3(), aj = rand3();
  check_joint("spherical",
              [&](int i, int j) { return std::make_unique<SphericalJoint>("s", i, si, j, sj); });
  check_joint("revolute",
              [&](int i, int j) { return std::make_unique<RevoluteJoint>("r", i, fi, j, fj); });
  check_joint("cylindrical",
              [&](int i, int j) { return std::make_unique<CylindricalJoint>("c", i, fi, j, fj); });
  check_joint("translational", [&](int i, int j) {
    return std::make_unique<TranslationalJoint>("t", i, fi, j, fj);
  });
  check_joint("fixed",
              [&](int i, int j) { return std::make_unique<FixedJoint>("f", i, fi, j, fj); });
  check_joint("universal", [&](int i, int j) {
    return std::make_unique<UniversalJoint>("u", i, si, ai, j, sj, aj);
  });
  check_joint("point-on-line",
              [&](int i, int j) { return std::make_unique<PointOnLine>("p", i, si, j, fj); });
  check_coordinate("driver(relative rotation)",
                   [&](int i, int j) { return relative_rotation("a", i, fi, j, fj); });
  check_coordinate("driver(axial)", [&](int i, int j) {
    return std::make_unique<AxialCoordinate>("x", i, fi, j, sj, 0.1);
  });
  check_coordinate("driver(distance)", [&](int i, int j) {
    return std::make_unique<DistanceCoordinate>("d", i, si, j, sj);
  });
  check_coordinate("driver(generalized q)", [&](int, int j) {
    return std::make_unique<GeneralizedCoordinate>("g", 7 * j + 4);
  });

  // Driver with acceleration: gamma = -h - f2 (Phi_tt = -f2).
  {
    System s;
    Body b;
    b.mass = 1.0;
    b.inertia = Mat3::Identity();
    const int j = s.add_body(b);
    auto& d = s.add_constraint(std::make_unique<Driver>(
        "d", std::make_unique<AxialCoordinate>("x", ground, fi, j, sj), Motion{0, 0, 2.5}));
    (void)d;
    randomise(s);
    VectorXd g0;
    s.constraint_gamma(g0);
    s.qd().setZero();
    s.constraint_gamma(g0);
    CHECK_CLOSE(g0(0), 2.5, 1e-12, 1e-12);  // at rest gamma is f2 itself
  }

  // Mass matrix: symmetric positive definite at random orientations.
  {
    System s;
    for (int k = 0; k < 3; ++k) {
      Body b;
      b.mass = 1.0 + k;
      const Mat3 R = rand_frame().axes;
      b.inertia = R * Vec3(0.5 + k, 1.0, 2.0).asDiagonal() * R.transpose();
      s.add_body(b);
    }
    randomise(s);
    for (int b = 0; b < 3; ++b) s.q().segment<4>(7 * b + 3).normalize();
    const MatrixXd M = s.mass_matrix();
    const double asym = (M - M.transpose()).cwiseAbs().maxCoeff();
    Eigen::SelfAdjointEigenSolver<MatrixXd> es(M);
    const double lmin = es.eigenvalues().minCoeff();
    std::printf("mass matrix: asymmetry %.2e, smallest eigenvalue %.4f\n", asym, lmin);
    CHECK(asym < 1e-14);
    CHECK(lmin > 0.0);
    // Kinetic energy from M equals the body-frame formula 1/2 m v^2 + 1/2 w'^T J' w' (p^T pd = 0).
    for (int b = 0; b < 3; ++b) {
      const Vec4 p = s.q().segment<4>(7 * b + 3);
      Vec4 pd = s.qd().segment<4>(7 * b + 3);
      s.qd().segment<4>(7 * b + 3) = pd - p * p.dot(pd);
    }
    const double T = 0.5 * s.qd().dot(M * s.qd());
    CHECK_CLOSE(T, s.kinetic_energy(), 1e-12, 1e-14);
  }
  return fmubif_test::report("mbs_joints");
}
