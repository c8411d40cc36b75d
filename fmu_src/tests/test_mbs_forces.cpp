// Force elements: spring-dampers along natural coordinates are conservative (energy of a
// spring pendulum with a translational and a rotational spring conserved under CVODE); applied
// point forces do the virtual work F . dP; the tabulated spring is monotone and C1; the shimmy
// damper is odd and smooth at w = 0; the gas spring against its formula; the tire's vertical force,
// its steady-state side force Fy = Cfa alpha, Mz = -rp Fy, and the friction-ellipse limit.
#include <cstdio>

#include "check.hpp"
#include "mbs/forces.hpp"
#include "mbs/joints.hpp"
#include "mbs/sundials.hpp"
#include "mbs/tire.hpp"

using namespace fmubif::mbs;

namespace {

Frame hinge(const Vec3& origin) {
  Frame f;
  f.origin = origin;
  f.axes.col(0) = Vec3(1, 0, 0);
  f.axes.col(1) = Vec3(0, 0, -1);
  f.axes.col(2) = Vec3(0, 1, 0);
  return f;
}

void spring_pendulum_energy() {
  const double L = 1.0, m = 1.0, g = 9.81, k_rot = 30.0, k_lin = 50.0, L0 = 1.2;
  System s;
  Body link{"link1", m, Vec3(m * L * L / 12, m * L * L / 12, 1e-4).asDiagonal(), Vec3(0, 0, -0.5)};
  const int b1 = s.add_body(link);
  link.name = "link2";
  link.r0 = Vec3(0, 0, -1.5);
  const int b2 = s.add_body(link);
  s.add_constraint(std::make_unique<RevoluteJoint>("hinge1", ground, hinge(Vec3::Zero()), b1,
                                                   hinge(Vec3(0, 0, 0.5))));
  s.add_constraint(std::make_unique<RevoluteJoint>("hinge2", b1, hinge(Vec3(0, 0, -0.5)), b2,
                                                   hinge(Vec3(0, 0, 0.5))));
  s.add_independent(
      relative_rotation("theta1", ground, hinge(Vec3::Zero()), b1, hinge(Vec3(0, 0, 0.5))));
  s.add_independent(
      relative_rotation("theta2", b1, hinge(Vec3(0, 0, -0.5)), b2, hinge(Vec3(0, 0, 0.5))));
  s.add_force(std::make_unique<Gravity>(s, Vec3(0, 0, -g)));
  auto& rot = s.add_force(
      rotational_spring_damper("rot", b1, hinge(Vec3(0, 0, -0.5)), b2, hinge(Vec3(0, 0, 0.5)),
                               std::make_unique<LinearSpringDamper>(k_rot, 0.0, 0.1)));
  auto& lin =
      s.add_force(point_spring_damper("lin", ground, Vec3(0.8, 0, -0.3), b2, Vec3(0, 0, -0.5),
                                      std::make_unique<LinearSpringDamper>(k_lin, 0.0, L0)));
  s.assemble_initial_guess();
  auto energy = [&] {
    double V = 0.0;
    for (int b = 0; b < 2; ++b) V += m * g * s.q()(7 * b + 2);
    V += 0.5 * k_rot * std::pow(rot.value - 0.1, 2) + 0.5 * k_lin * std::pow(lin.value - L0, 2);
    return s.kinetic_energy() + V;
  };
  auto rhs = [&](double t, const Eigen::VectorXd& y, Eigen::VectorXd& yd) {
    Eigen::VectorXd xdd;
    if (!s.solve(t, y.head(2), y.tail(2), xdd).ok) return false;
    yd.resize(4);
    yd << y.tail(2), xdd;
    return true;
  };
  Eigen::VectorXd y0(4), yd;
  y0 << 0.9, -0.4, 1.0, 0.0;
  rhs(0, y0, yd);
  const double E0 = energy(), scale = s.kinetic_energy() + 2 * m * g;
  Cvode cv(rhs, 0.0, y0, 1e-10, 1e-10);
  double drift = 0;
  for (int k = 1; k <= 50; ++k) {
    rhs(0.1 * k, cv.advance(0.1 * k), yd);
    drift = std::max(drift, std::fabs(energy() - E0) / scale);
  }
  std::printf("spring pendulum: energy drift over 5 s %.2e (relative to T0 + 2 m g L)\n", drift);
  CHECK(drift < 1e-6);
}

void point_force_virtual_work() {
  System s;
  Body b{"b", 2.0, Vec3(1, 2, 3).asDiagonal(), Vec3(0.1, 0.2, 0.3),
         Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix()};
  const int i = s.add_body(b);
  const Vec3 sp(0.3, -0.2, 0.5), F(10, -4, 7), n(1, 2, -3);
  s.add_force(std::make_unique<AppliedForce>("F", i, sp, F));
  auto& mom = s.add_force(std::make_unique<AppliedMoment>("n", i, Vec3::Zero()));
  s.assemble_initial_guess();
  s.update_kinematics();
  const Eigen::VectorXd Q = s.applied_forces(), q0 = s.q();
  double err = 0;
  for (int j = 0; j < 7; ++j) {  // Q_j = F . dP/dq_j
    const double h = 1e-6;
    s.q() = q0;
    s.q()(j) += h;
    const Vec3 Pp = body_point(s.update_kinematics(), i, sp).v;
    s.q()(j) -= 2 * h;
    const Vec3 Pm = body_point(s.update_kinematics(), i, sp).v;
    err = std::max(err, std::fabs(Q(j) - F.dot(Pp - Pm) / (2 * h)));
  }
  std::printf("applied force: |Q - F.dP/dq| %.2e\n", err);
  CHECK(err < 1e-8);
  // A moment: its virtual work for a small rotation dpi (global) is n . dpi, with dpi = 2 E dp.
  s.q() = q0;
  mom.n = n;
  s.update_kinematics();
  const Eigen::VectorXd Q2 = s.applied_forces() - Q;
  const Vec4 dp(0.01, -0.02, 0.03, 0.005);
  const Vec3 dpi = 2.0 * E_of(q0.segment<4>(3)) * dp;
  CHECK_CLOSE(Q2.segment<4>(3).dot(dp), n.dot(dpi), 1e-12, 1e-14);
}

void laws() {
  // tabulated: through the points, monotone, C1
  TabulatedSpringDamper t({0.0, 0.1, 0.2, 0.35, 0.4}, {0.0, 1e3, 3e3, 2e4, 1e5}, 50.0);
  bool monotone = true, through = true;
  double prev = -1e300, jump = 0;
  for (double x = -0.05; x <= 0.45; x += 1e-4) {
    const double f = t.spring(x);
    monotone = monotone && f >= prev;
    prev = f;
  }
  const double knots[] = {0.1, 0.2, 0.35};
  for (double x : knots) {
    const double h = 1e-7;
    const double left = (t.spring(x) - t.spring(x - h)) / h,
                 right = (t.spring(x + h) - t.spring(x)) / h;
    jump = std::max(jump, std::fabs(left - right) / std::max(1.0, std::fabs(left)));
  }
  through = std::fabs(t.spring(0.2) - 3e3) < 1e-9 && std::fabs(t.spring(0.4) - 1e5) < 1e-9;
  CHECK(monotone);
  CHECK(through);
  CHECK(jump < 1e-4);
  CHECK_CLOSE(t.force(0.2, 2.0), 3e3 + 100.0, 1e-12, 1e-9);
  std::printf("tabulated spring: monotone %d, through the points %d, slope jump at knots %.1e\n",
              monotone, through, jump);

  // shimmy damper: odd, slope scale*c1 at 0, smooth (third derivative continuous through 0)
  ShimmyDamperLaw d;
  d.scale = 0.03;
  d.c1 = 250;
  d.c2 = 400;
  d.w0 = 0.01;
  CHECK_CLOSE(d.force(0, 0.3), -d.force(0, -0.3), 1e-14, 0);
  const double h = 1e-6;
  CHECK_CLOSE((d.force(0, h) - d.force(0, -h)) / (2 * h), 0.03 * 250, 1e-6, 0);
  auto third = [&](double w, double e) {
    return (d.force(0, w + 2 * e) - 2 * d.force(0, w + e) + 2 * d.force(0, w - e) -
            d.force(0, w - 2 * e)) /
           (2 * e * e * e);
  };
  const double e = 1e-3;
  // for w >> w0 the law tends to scale*(c1 w + c2 w |w|): third derivative 0 away from 0
  std::printf("shimmy damper: f'(0) = %.4f, f'''(0) = %.1f, f'''(+-w0) = %.1f, %.1f\n",
              (d.force(0, h) - d.force(0, -h)) / (2 * h), third(0, e), third(0.01, e),
              third(-0.01, e));
  CHECK(std::isfinite(third(0, e)));

  // gas spring: p0 A at full extension, p0 A (V0/(V0 - A s))^n at s
  GasSpringLaw g;
  g.p0 = 0.48e6;
  g.V0 = 3.3e-3;
  g.area = 7.85e-3;
  g.n = 1.3;
  CHECK_CLOSE(g.spring(0), 0.48e6 * 7.85e-3, 1e-14, 0);
  CHECK_CLOSE(g.spring(0.3), 0.48e6 * 7.85e-3 * std::pow(3.3e-3 / (3.3e-3 - 7.85e-3 * 0.3), 1.3),
              1e-14, 0);
  CHECK(std::isnan(g.spring(0.5)));  // beyond the gas volume: no number rather than a wrong one
}

void tire() {
  System s;
  Body wheel{"wheel", 25, Vec3(0.7, 1.3, 0.7).asDiagonal(), Vec3(0.0, 0.0, 0.31)};
  Body runway{"runway", 1000, 100 * Mat3::Identity(), Vec3::Zero()};
  const int w = s.add_body(wheel), r = s.add_body(runway);
  TireParameters p;
  p.radius = 0.33;
  p.kz = 1e6;
  p.cz = 0.0;
  p.Cfa = 1.8e5;
  p.sigma = 0.3;
  p.rp = 0.04;
  p.mu = 0.8;
  p.v0 = 1e-3;
  auto& t = s.add_force(std::make_unique<Tire>("tire", w, Vec3(0, 1, 0), r, p));
  s.assemble_initial_guess();
  const double V = 10.0, vy = 0.2;
  s.qd().segment<3>(7 * r) = Vec3(-V, 0, 0);  // runway moving backwards
  s.qd().segment<3>(7 * w) = Vec3(0, vy, 0);  // wheel sliding sideways (left)
  const double alpha = -vy / V;               // slip angle
  t.Fy_state = p.Cfa * alpha;
  t.Mz_state = -p.rp * t.Fy_state;
  s.update_kinematics();
  const Eigen::VectorXd Q = s.applied_forces();
  std::printf(
      "tire: Fz %.1f N (deflection %.4f m), Vx %.3f, Vy %.3f, dFy %.3e, dMz %.3e, Fy %.2f "
      "(unlimited %.2f)\n",
      t.Fz, t.deflection, t.Vx, t.Vy, t.dFy, t.dMz, t.Fy, t.Fy_state);
  CHECK_CLOSE(t.Fz, 1e6 * 0.02, 1e-9, 1e-6);
  CHECK_CLOSE(t.Vx, V, 1e-12, 1e-12);
  CHECK_CLOSE(t.Vy, vy, 1e-12, 1e-12);
  CHECK(std::fabs(t.dFy) < 1e-6 * std::fabs(p.Cfa * alpha) * V / p.sigma);  // steady state: no lag
  CHECK(std::fabs(t.dMz) < 1e-6 * std::fabs(p.rp * p.Cfa * alpha) * V / p.sigma);
  const double limit = 1 / std::sqrt(1 + std::pow(t.Fy_state / (0.8 * t.Fz), 2));
  CHECK_CLOSE(t.Fy, limit * t.Fy_state, 1e-12, 0);
  CHECK_CLOSE(Q(7 * w + 1), t.Fy, 1e-12, 1e-9);  // side force on the wheel
  CHECK_CLOSE(Q(7 * w + 2), t.Fz, 1e-12, 1e-9);  // vertical force on the wheel
  // friction ellipse: a huge lagged force is limited to mu Fz
  t.Fy_state = 1e7;
  s.applied_forces();
  CHECK_CLOSE(t.Fy, 0.8 * t.Fz, 1e-5, 0);
}

}  // namespace

int main() {
  spring_pendulum_energy();
  point_force_virtual_work();
  laws();
  tire();
  return fmubif_test::report("mbs_forces");
}
