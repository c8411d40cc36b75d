// A conservative double pendulum of two rigid links and two revolute joints, independent
// coordinates the two joint angles, integrated over 10 s with CVODE (BDF, rtol = atol = 1e-10):
// the total energy is conserved to 1e-6 relative, and the position constraints hold to 1e-10
// after every derivative evaluation. Also: partitioning by full pivoting finds 2 coordinates.
#include <cstdio>

#include "check.hpp"
#include "mbs/forces.hpp"
#include "mbs/joints.hpp"
#include "mbs/sundials.hpp"

using namespace fmubif::mbs;

namespace {

const double L = 1.0, m = 1.0, g = 9.81;

Frame hinge(const Vec3& origin) {
  Frame f;
  f.origin = origin;
  f.axes.col(0) = Vec3(1, 0, 0);
  f.axes.col(1) = Vec3(0, 0, -1);
  f.axes.col(2) = Vec3(0, 1, 0);  // joint axis along global y
  return f;
}

void build(System& s, bool natural) {
  Body link;
  link.mass = m;
  link.inertia = Vec3(m * L * L / 12, m * L * L / 12, 1e-4).asDiagonal();
  link.name = "link1";
  link.r0 = Vec3(0.1, 0, -0.5 * L);
  const int b1 = s.add_body(link);
  link.name = "link2";
  link.r0 = Vec3(0.3, 0, -1.5 * L);
  const int b2 = s.add_body(link);
  s.add_constraint(std::make_unique<RevoluteJoint>("hinge1", ground, hinge(Vec3::Zero()), b1,
                                                   hinge(Vec3(0, 0, 0.5 * L))));
  s.add_constraint(std::make_unique<RevoluteJoint>("hinge2", b1, hinge(Vec3(0, 0, -0.5 * L)), b2,
                                                   hinge(Vec3(0, 0, 0.5 * L))));
  s.add_force(std::make_unique<Gravity>(s, Vec3(0, 0, -g)));
  if (natural) {
    s.add_independent(
        relative_rotation("theta1", ground, hinge(Vec3::Zero()), b1, hinge(Vec3(0, 0, 0.5 * L))));
    s.add_independent(relative_rotation("theta2", b1, hinge(Vec3(0, 0, -0.5 * L)), b2,
                                        hinge(Vec3(0, 0, 0.5 * L))));
  }
  s.assemble_initial_guess();
}

double energy(System& s) {
  double V = 0.0;
  for (int b = 0; b < s.n_bodies(); ++b)
    V += s.body(b).mass * g * (s.q()(7 * b + 2) + 2.0 * L);  // zero hanging straight down
  return s.kinetic_energy() + V;
}

}  // namespace

int main() {
  System s;
  build(s, true);
  std::string why;
  CHECK(s.check_independent(why));
  CHECK(s.n_constraints() == 12 && s.n_coordinates() == 14 && s.n_independent() == 2);

  Eigen::VectorXd y0(4);
  y0 << 1.2, -0.6, 0.0, 0.0;
  double max_residual = 0.0;
  int evaluations = 0;
  auto rhs = [&](double t, const Eigen::VectorXd& y, Eigen::VectorXd& yd) {
    Eigen::VectorXd xdd;
    const SolveReport r = s.solve(t, y.head(2), y.tail(2), xdd);
    if (!r.ok) {
      std::printf("%s\n", r.message.c_str());
      return false;
    }
    max_residual = std::max(max_residual, r.residual);
    ++evaluations;
    yd.resize(4);
    yd << y.tail(2), xdd;
    return true;
  };
  Eigen::VectorXd yd;
  CHECK(rhs(0.0, y0, yd));
  const double E0 = energy(s);
  Cvode cv(rhs, 0.0, y0, 1e-10, 1e-10);
  double drift = 0.0;
  for (int k = 1; k <= 100; ++k) {
    const Eigen::VectorXd y = cv.advance(0.1 * k);
    rhs(0.1 * k, y, yd);
    drift = std::max(drift, std::fabs(energy(s) - E0) / E0);
  }
  std::printf(
      "double pendulum: E0 = %.6f J, max relative energy drift over 10 s %.2e, %ld steps, "
      "%d evaluations, max constraint residual %.2e\n",
      E0, drift, cv.steps(), evaluations, max_residual);
  CHECK(drift < 1e-6);
  CHECK(max_residual < 1e-10);

  // Partitioning by Gaussian elimination with full pivoting picks 2 generalized coordinates.
  System p;
  build(p, false);
  p.q() = s.q();
  const std::vector<int> chosen = p.choose_independent_by_pivoting();
  CHECK(chosen.size() == 2);
  CHECK(p.check_independent(why));
  std::printf("pivoting chose %s and %s\n", p.independent(0).name().c_str(),
              p.independent(1).name().c_str());
  // Solving positions for the chosen values from a perturbed guess returns the same configuration.
  const Eigen::VectorXd target = p.independent_values(), q_ref = p.q();
  p.q() += 0.05 * Eigen::VectorXd::Ones(p.n_coordinates());
  const SolveReport r = p.solve_positions(0.0, target);
  CHECK(r.ok);
  std::printf("pivoted re-assembly: %d iterations, |q - q_ref| %.2e\n", r.iterations,
              (p.q() - q_ref).cwiseAbs().maxCoeff());
  CHECK((p.q() - q_ref).cwiseAbs().maxCoeff() < 1e-10);
  return fmubif_test::report("mbs_pendulum");
}
