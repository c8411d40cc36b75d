// A slider-crank (crank revolute to ground, rod spherical to the crank and universal to the slider,
// slider translational along x) driven at constant crank speed: slider position, velocity and
// acceleration against the closed form x = r cos(th) + sqrt(l^2 - r^2 sin^2(th)) and its time
// derivatives; a failed assembly is reported with the constraint, residual and iterations.
#include <cstdio>

#include "check.hpp"
#include "mbs/joints.hpp"

using namespace fmubif::mbs;

namespace {

const double r = 0.2, l = 0.6, omega = 3.0, th0 = 0.4;

Frame about_y(const Vec3& origin) {
  Frame f;
  f.origin = origin;
  f.axes.col(0) = Vec3(1, 0, 0);
  f.axes.col(1) = Vec3(0, 0, -1);
  f.axes.col(2) = Vec3(0, 1, 0);
  return f;
}

// Closed form with th positive about +y: crank tip at r (cos th, 0, -sin th).
double x_of(double th) {
  return r * std::cos(th) + std::sqrt(l * l - r * r * std::sin(th) * std::sin(th));
}

}  // namespace

int main() {
  System s;
  // Bodies near (not at) their positions at th0; frames aligned with global axes there, so the
  // crank angle coordinate (rotation from that orientation) is th - th0.
  const Vec3 tip(r * std::cos(th0), 0, -r * std::sin(th0));
  const Vec3 pin(x_of(th0), 0, 0);
  Body crank{"crank", 1.0, Vec3(0.01, 0.01, 0.01).asDiagonal(), 0.5 * tip + Vec3(0.01, 0, 0.02)};
  Body rod{"rod", 2.0, Vec3(0.06, 0.06, 0.06).asDiagonal(),
           0.5 * (tip + pin) + Vec3(-0.02, 0.01, 0)};
  Body slider{"slider", 3.0, Vec3(0.1, 0.1, 0.1).asDiagonal(), pin + Vec3(0.03, 0, 0)};
  const int c = s.add_body(crank), d = s.add_body(rod), e = s.add_body(slider);
  const Vec3 rc = 0.5 * tip, rr = 0.5 * (tip + pin);
  s.add_constraint(std::make_unique<RevoluteJoint>("crank bearing", ground, about_y(Vec3::Zero()),
                                                   c, about_y(-rc)));
  s.add_constraint(std::make_unique<SphericalJoint>("crank pin", c, tip - rc, d, tip - rr));
  const Vec3 along = (pin - tip).normalized(), normal = Vec3(0, 1, 0).cross(along);
  s.add_constraint(std::make_unique<UniversalJoint>("wrist pin", d, pin - rr, normal, e,
                                                    Vec3::Zero(), Vec3(0, 1, 0)));
  Frame guide;
  guide.axes.col(0) = Vec3(0, 1, 0);
  guide.axes.col(1) = Vec3(0, 0, 1);
  guide.axes.col(2) = Vec3(1, 0, 0);  // slide along global x
  s.add_constraint(std::make_unique<TranslationalJoint>("slide", ground, guide, e, guide));
  auto& drive = s.add_constraint(std::make_unique<Driver>(
      "crank drive",
      relative_rotation("crank angle", ground, about_y(Vec3::Zero()), c, about_y(-rc)),
      Motion{0.0, omega, 0.0}));
  s.assemble_initial_guess();
  std::string why;
  CHECK(s.check_independent(why));
  CHECK(s.n_coordinates() == 21 && s.n_constraints() == 21);

  double ex = 0, ev = 0, ea = 0;
  int max_it = 0;
  for (int k = 0; k <= 40; ++k) {
    const double t = 0.05 * k, th = th0 + omega * t;  // over 6 rad: the angle wraps past pi
    Eigen::VectorXd none(0), xdd;
    const SolveReport rep = s.solve(t, none, none, xdd);
    CHECK(rep.ok);
    max_it = std::max(max_it, rep.iterations);
    const double sn = std::sin(th), cs = std::cos(th), w = std::sqrt(l * l - r * r * sn * sn);
    const double x = x_of(th);
    const double dx = -r * sn - r * r * sn * cs / w;  // dx/dth
    const double d2x =
        -r * cs - r * r * (cs * cs - sn * sn) / w - std::pow(r * r * sn * cs, 2) / (w * w * w);
    ex = std::max(ex, std::fabs(s.q()(7 * e) - x));
    ev = std::max(ev, std::fabs(s.qd()(7 * e) - omega * dx));
    ea = std::max(ea, std::fabs(s.qdd()(7 * e) - omega * omega * d2x));
  }
  std::printf(
      "slider-crank vs closed form over 41 positions: |x| %.2e m, |v| %.2e m/s, |a| %.2e m/s2, "
      "max %d Newton iterations\n",
      ex, ev, ea, max_it);
  CHECK(ex < 1e-12);
  CHECK(ev < 1e-11);
  CHECK(ea < 1e-9);

  // Honest failure: an impossible drive reports the constraint, the residual and the iterations.
  drive.motion.f0 = std::nan("");  // nothing can satisfy it
  Eigen::VectorXd none(0), xdd;
  const SolveReport bad = s.solve(0.0, none, none, xdd);
  CHECK(!bad.ok);
  std::printf("failure message: %s\n", bad.message.c_str());
  CHECK(bad.message.find("crank drive") != std::string::npos);
  return fmubif_test::report("mbs_slider_crank");
}
