// The derivative request of System against a dense reference built here from the public pieces
// (Phi_q, C_q, M, Q, gamma, h_C; one FullPivLU of the augmented matrix [M Phi_q^T; Phi_q 0] and
// one of [Phi_q; C_q]), on the double pendulum, the free slider-crank and the flexible pendulum:
//  - qd, qdd, lambda and xdd agree to 1e-11 relative (both are exact up to round-off; the bound
//    leaves a few hundred ulps for the conditioning of the two different eliminations), for
//    a walk of states with small steps (the factorisation reused with refinement), large
//    jumps (refactorised) and repeated states (no factorisation at all);
//  - a second system that reaches each state from its nominal guess gives the same xdd to 1e-12
//    relative (the result does not depend on the order of the calls);
//  - repeated calls at one configuration factorise nothing.
#include <cstdio>
#include <vector>

#include "check.hpp"
#include "mbs_test_models.hpp"

using namespace fmubif::mbs;
using fmubif_test::DoublePendulum;
using fmubif_test::FlexiblePendulum;
using fmubif_test::SliderCrank;

namespace {

double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1e-300, b.cwiseAbs().maxCoeff());
}

struct Reference {
  Eigen::VectorXd qd, qdd, lambda, xdd;
};

// At the system's current q (from its own position solve): velocities from [Phi_q; C_q], the
// augmented system for accelerations and multipliers, xdd = C_q qdd + h_C.
Reference reference(System& s, const Eigen::VectorXd& xd) {
  const int n = s.n_coordinates(), nc = s.n_constraints(), ni = s.n_independent();
  Reference r;
  Eigen::MatrixXd Phi_q, Jc = Eigen::MatrixXd::Zero(ni, n);
  Eigen::VectorXd nu, gamma, hc(ni);
  s.constraint_jacobian(Phi_q);
  s.constraint_nu(nu);
  const Kinematics& k = s.update_kinematics();
  for (int i = 0; i < ni; ++i) {
    const ScalarExpr c = s.independent(i).evaluate(k);
    for (int b = 0; b < c.n; ++b) {
      Jc.block<1, 7>(i, s.offset(c.body[b])) += c.J[b];
      if (c.Je[b].size()) Jc.block(i, s.offset(c.body[b]) + 7, 1, c.Je[b].size()) += c.Je[b];
    }
  }
  Eigen::MatrixXd J(n, n);
  J << Phi_q, Jc;
  Eigen::VectorXd rhs(n);
  rhs << nu, xd;
  r.qd = Eigen::FullPivLU<Eigen::MatrixXd>(J).solve(rhs);
  const Eigen::VectorXd q_keep = s.qd();
  s.qd() = r.qd;
  s.constraint_gamma(gamma);
  const Kinematics& k2 = s.update_kinematics();
  for (int i = 0; i < ni; ++i) hc(i) = s.independent(i).evaluate(k2).h;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n + nc, n + nc);
  K.topLeftCorner(n, n) = s.mass_matrix();
  K.topRightCorner(n, nc) = Phi_q.transpose();
  K.bottomLeftCorner(nc, n) = Phi_q;
  Eigen::VectorXd b(n + nc);
  b << s.applied_forces() + s.quadratic_velocity_forces(), gamma;
  const Eigen::VectorXd sol = Eigen::FullPivLU<Eigen::MatrixXd>(K).solve(b);
  r.qdd = sol.head(n);
  r.lambda = sol.tail(nc);
  r.xdd = Jc * r.qdd + hc;
  s.qd() = q_keep;
  return r;
}

template <class Model>
void walk(const char* name, const std::vector<double>& x0, const std::vector<double>& xd0,
          int n_large) {
  System s, fresh;
  Model m(s), mf(fresh);
  const int ni = s.n_independent();
  // Lists long enough.
  Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(x0.data(), x0.size()).head(ni);
  Eigen::VectorXd xd = Eigen::Map<const Eigen::VectorXd>(xd0.data(), xd0.size()).head(ni);
  double e_qd = 0, e_qdd = 0, e_lambda = 0, e_xdd = 0, e_order = 0;
  // steps: tiny (a difference quotient's), small (an integrator's), large (a continuation's), none
  const double steps[] = {1e-8, 1e-8, 1e-4, 1e-4, 3e-2, 0.0, 0.0, 1e-6, 0.1, 0.0};
  long f_repeat = 0;
  for (int k = 0; k < 10; ++k) {
    for (int i = 0; i < ni; ++i) {
      const double scale = i < n_large ? 1.0 : 0.01;  // modal coordinates move less
      x(i) += scale * steps[k] * (1.0 + 0.3 * i) * ((k + i) % 2 ? 1 : -1);
      xd(i) += scale * 10 * steps[k] * (0.5 - 0.2 * i);
    }
    const long f0 = s.factorizations();
    Eigen::VectorXd xdd, xdd_fresh;
    const SolveReport rep = s.solve(0.0, x, xd, xdd);
    CHECK(rep.ok);
    if (!rep.ok) std::printf("%s\n", rep.message.c_str());
    if (steps[k] == 0.0) f_repeat += s.factorizations() - f0;
    const Reference ref = reference(s, xd);
    e_qd = std::max(e_qd, rel(s.qd(), ref.qd));
    e_qdd = std::max(e_qdd, rel(s.qdd(), ref.qdd));
    e_lambda = std::max(e_lambda, rel(s.lambda(), ref.lambda));
    e_xdd = std::max(e_xdd, rel(xdd, ref.xdd));
    fresh.assemble_initial_guess();
    const SolveReport rf = fresh.solve(0.0, x, xd, xdd_fresh);
    CHECK(rf.ok);
    if (!rf.ok) {
      std::printf("%s: from the nominal guess: %s\n", name, rf.message.c_str());
      continue;
    }
    e_order = std::max(e_order, rel(xdd, xdd_fresh));
  }
  std::printf(
      "%s: %d coordinates, %d constraints; max relative difference to the dense reference: qd "
      "%.1e, qdd %.1e, lambda %.1e, xdd %.1e; to a fresh solve %.1e; %ld factorisations in all, "
      "%ld at repeated states\n",
      name, s.n_coordinates(), s.n_constraints(), e_qd, e_qdd, e_lambda, e_xdd, e_order,
      s.factorizations(), f_repeat);
  CHECK(e_qd < 1e-11);
  CHECK(e_qdd < 1e-11);
  CHECK(e_lambda < 1e-11);
  CHECK(e_xdd < 1e-11);
  CHECK(e_order < 1e-12);
  CHECK(f_repeat == 0);
  CHECK(s.factorizations() < 10 * 2);
}

}  // namespace

int main() {
  walk<DoublePendulum>("double pendulum", {0.7, -0.4}, {1.5, -2.0}, 2);
  walk<SliderCrank>("slider-crank", {0.3}, {2.5}, 1);
  walk<FlexiblePendulum>(
      "flexible pendulum",
      {0.5, 0.01, -0.004, 0.002, 0.001, -0.003, 0.002, 0.001, 0.0005, -0.001, 0.0, 0.001, 0.0,
       0.002},
      {1.0, 0.1, -0.05, 0.02, 0.01, 0.03, -0.02, 0.01, 0.005, -0.01, 0.0, 0.01, 0.0, 0.02}, 1);
  return fmubif_test::report("mbs_solver");
}
