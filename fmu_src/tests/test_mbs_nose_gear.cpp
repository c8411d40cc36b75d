// The NoseGear mechanism without FMI (flexible cylinder, piston and torque links):
//  - its size with 0 and 10 normal modes per body, and the independence of its coordinates;
//  - the static equilibrium: the stroke of the hand-calculated gas balance (the bearings carry no
//    axial force, the symmetric scissor no vertical force at its apex);
//  - the constraint Jacobian of the assembled gear against central differences, modal columns
//    included, and the velocity and acceleration constraints after a solve;
//  - the gear's static stiffnesses at the settled load, which replace the old lumped springs:
//    yaw of the piston relative to the cylinder (torque links, tube torsion; the old k_yaw was
//    1e5 N m/rad, these links are 2.5 times stiffer, see below) and bending at the housing,
//    F L^2 / deflection for a force at the axle on the strut axis (the old k_bend = 5e6 N m/rad),
//    lateral and fore-aft (equal: round tubes, the links' compliance is yaw only);
//  - the exact Jacobian (NoseGearSystem::jacobian: states, tire states, V, Fz) against
//    fourth-order central differences on every column, with 0 and 10 normal modes.
#include <algorithm>
#include <cstdio>

#include "check.hpp"
#include "models/nose_gear/gear.hpp"

using namespace fmubif;

namespace {

// Position of the axle's point on the strut axis (the piston's bottom node).
mbs::Vec3 axle_point(gear::NoseGearSystem& g, const gear::Structure& st) {
  const mbs::System& s = g.system();
  const int o = s.offset(gear::AXLE);
  return s.q().segment<3>(o) + mbs::A_of(s.q().segment<4>(o + 3)) * mbs::Vec3(st.trail / 2, 0, 0);
}

void stiffness(const gear::Structure& st) {
  gear::NoseGearSystem g(st);
  const gear::Forces f;
  std::vector<double> x0;
  CHECK(g.static_equilibrium(f, x0));
  const mbs::Vec3 p0 = axle_point(g, st);
  const double L = -p0.z() + g.system().q()(2);  // below the housing (airframe origin)
  auto& moment = g.system().add_force(
      std::make_unique<mbs::AppliedMoment>("test moment", gear::AXLE, mbs::Vec3::Zero()));
  auto& force = g.system().add_force(std::make_unique<mbs::AppliedForce>(
      "test force", gear::AXLE, mbs::Vec3(st.trail / 2, 0, 0), mbs::Vec3::Zero()));
  // Yaw: a moment about the strut axis on the axle, the steering held at zero.
  const double T = 1000.0;
  moment.n = mbs::Vec3(0, 0, T);
  std::vector<double> x = x0;
  CHECK(g.static_equilibrium(f, x, gear::steering));
  const double k_yaw = T / g.measure(gear::TORSION);
  moment.n = mbs::Vec3::Zero();
  // Bending: a force at the axle's point on the strut axis, lateral then fore-aft.
  const double F = 1000.0;
  double k_bend[2];
  for (int d = 0; d < 2; ++d) {
    mbs::Vec3 load = mbs::Vec3::Zero();
    load(d) = F;
    force.F = load;
    x = x0;
    CHECK(g.static_equilibrium(f, x, gear::steering));
    k_bend[d] = F * L * L / (axle_point(g, st) - p0)(d);
  }
  std::printf(
      "%d normal modes: yaw stiffness %.4g N m/rad (lumped before: 1e5), bending at the housing "
      "over L = %.3f m: lateral %.4g, fore-aft %.4g N m/rad (lumped before: 5e6)\n",
      st.normal_modes, k_yaw, L, k_bend[1], k_bend[0]);
  // 2.5 times the lumped 1e5: with links of 1e5 the torsion mode sat at 33 Hz instead of the
  // lumped model's 44-56 Hz and fluttered with the tire under the nominal damper (README,
  // "Calibration"); these links put it back at 45-60 Hz.
  CHECK_CLOSE(k_yaw, 2.5e5, 0.1, 0.0);
  CHECK_CLOSE(k_bend[1], 5e6, 0.1, 0.0);
  CHECK_CLOSE(k_bend[0], k_bend[1], 0.02, 0.0);
}

// NoseGearSystem::jacobian (exact, System::solve_tangents in passes of <= 16 lanes) against
// fourth-order central differences of evaluate() on every column: x, xd, the tire states, V, Fz.
// The derivatives' rows: each column's error relative to max(|column|_inf, floor), the floor
// being the round-off of the differences (|f|_inf eps / h, as a derivative). A measure's row
// (torsion, bending, tire and shock forces, in units of their own, some near zero at rest) as
// the changes it predicts over each column's step h: the worst |J - FD| h relative to the
// largest |J| h of the row. Returns the worst relative error.
double check_jacobian(gear::NoseGearSystem& g, gear::Forces f, const std::vector<double>& x,
                      const std::vector<double>& xd, double Fy, double Mz, const char* where) {
  const int n = g.n_coords(), m = 2 * n + 4;
  std::vector<double> xdd(n);
  double dFy, dMz;
  CHECK(g.evaluate(f, x.data(), xd.data(), Fy, Mz, xdd.data(), &dFy, &dMz).ok);
  Eigen::MatrixXd J;
  std::string why;
  const bool ok = g.jacobian(J, why);
  CHECK(ok);
  if (!ok) {
    std::printf("jacobian failed at %s: %s\n", where, why.c_str());
    return 1.0;
  }
  const int nm = gear::n_measures, rows = 2 * n + 2 + nm;
  CHECK(J.rows() == rows && J.cols() == m);
  std::vector<double> z(x);
  z.insert(z.end(), xd.begin(), xd.end());
  z.insert(z.end(), {Fy, Mz, f.V, f.Fz});
  auto F = [&](const std::vector<double>& v) {
    gear::Forces ff = f;
    ff.V = v[2 * n + 2];
    ff.Fz = v[2 * n + 3];
    Eigen::VectorXd out(rows);
    std::vector<double> a(n);
    double r1, r2;
    CHECK(g.evaluate(ff, v.data(), v.data() + n, v[2 * n], v[2 * n + 1], a.data(), &r1, &r2).ok);
    for (int i = 0; i < n; ++i) out(i) = v[n + i], out(n + i) = a[i];
    out(2 * n) = r1;
    out(2 * n + 1) = r2;
    for (int k = 0; k < nm; ++k) out(2 * n + 2 + k) = g.measure(static_cast<gear::Measure>(k));
    return out;
  };
  const double eps = 2.2e-16;
  double worst = 0.0, worst_measure = 0.0;
  int worst_col = -1, worst_row = -1;
  Eigen::ArrayXXd change(nm, m), miss(nm, m);  // |J| h and |J - FD| h
  for (int j = 0; j < m; ++j) {
    double
        h;  // ~1e-3 of each variable's scale, 1e-2 for the rates (xdd is nearly quadratic in them)
    if (j < n)
      h = j < gear::n_rigid_coords ? 1e-4 : 1e-3 * g.modal()[j - gear::n_rigid_coords].nominal;
    else if (j < 2 * n)
      h = j - n == gear::steering ? 1e-4  // the damper's |w| is smoothed over w0 = 0.01 rad/s
          : j - n < gear::n_rigid_coords ? 1e-2
                                         : g.modal()[j - n - gear::n_rigid_coords].nominal;
    else
      h = j == 2 * n       ? 1.0
          : j == 2 * n + 1 ? 0.1
          : j == 2 * n + 2 ? 1e-3
                           : 1e3;  // Fz: linear, a long step
    std::vector<double> v = z;
    v[j] = z[j] + 2 * h;
    const Eigen::VectorXd f2 = F(v);
    v[j] = z[j] + h;
    const Eigen::VectorXd f1 = F(v);
    v[j] = z[j] - h;
    const Eigen::VectorXd m1 = F(v);
    v[j] = z[j] - 2 * h;
    const Eigen::VectorXd m2 = F(v);
    const Eigen::VectorXd fd = (8 * (f1 - m1) - (f2 - m2)) / (12 * h);
    const auto der = Eigen::seqN(0, 2 * n + 2);
    const double floor = 1e3 * eps * f1(der).cwiseAbs().maxCoeff() / h;
    const double e = (J.col(j)(der) - fd(der)).cwiseAbs().maxCoeff() /
                     std::max(J.col(j)(der).cwiseAbs().maxCoeff(), floor);
    if (e > worst) worst = e, worst_col = j;
    const auto measures = Eigen::seqN(2 * n + 2, nm);
    change.col(j) = J.col(j)(measures).array().abs() * h;
    miss.col(j) = (J.col(j)(measures) - fd(measures)).array().abs() * h;
  }
  for (int k = 0; k < nm; ++k) {
    const double em = miss.row(k).maxCoeff() / change.row(k).maxCoeff();
    if (!(em <= worst_measure)) worst_measure = em, worst_row = k;
  }
  std::printf(
      "exact Jacobian (%d x %d) at %s: worst column %d, relative error %.2e against central "
      "differences; measures: worst %d, %.2e\n",
      rows, m, where, worst_col, worst, worst_row, worst_measure);
  CHECK(worst < 1e-6);
  CHECK(worst_measure < 1e-6);
  return std::max(worst, worst_measure);
}

}  // namespace

int main() {
  gear::Structure st;
  gear::Forces f;
  gear::NoseGearSystem g(st);
  mbs::System& s = g.system();
  std::printf(
      "NoseGear: %d bodies, %d coordinates (%d modal), %d constraints, %d independent "
      "coordinates\n",
      s.n_bodies(), s.n_coordinates(), s.n_modal(), s.n_constraints(), s.n_independent());
  CHECK(s.n_bodies() == 8 && s.n_coordinates() == 85 && s.n_modal() == 29 &&
        s.n_constraints() == 53 && s.n_independent() == 32);
  // the paper's independent-state count: 2 * 32 + 2 tire states = 66
  CHECK(s.n_coordinates() - s.n_constraints() == s.n_independent());
  const double s0 = gear::static_stroke(st, f);
  g.assemble_guess(s0);
  std::string why;
  CHECK(s.check_independent(why));

  // Static equilibrium, deformed under its load. Without trail nothing bends the strut and the
  // stroke is the gas balance's exactly; with it, the tire load behind the axis bends the strut
  // fore and aft, the bearings' reactions act on slightly sloped curves and the stroke is measured
  // along the bent axis: 1.3e-5 m less (a 3 N change of the gas force).
  std::vector<double> x;
  gear::Structure st0 = st;
  st0.trail = 0.0;
  gear::NoseGearSystem g0(st0);
  CHECK(g0.static_equilibrium(f, x));
  std::printf("static equilibrium without trail: stroke %.12f m, hand %.12f m\n", x[gear::stroke],
              gear::static_stroke(st0, f));
  CHECK_CLOSE(x[gear::stroke], gear::static_stroke(st0, f), 0.0, 1e-9);
  x.clear();
  CHECK(g.static_equilibrium(f, x));
  std::printf("static equilibrium: stroke %.9f m, hand %.9f m; airframe %.6f m (rigid %.6f m)\n",
              x[gear::stroke], s0, x[gear::airframe_z], gear::static_height(st, f, s0));
  CHECK_CLOSE(x[gear::stroke], s0, 0.0, 3e-5);

  // a displaced, moving configuration: the Jacobian of all constraints against differences
  const int n = g.n_coords();
  std::vector<double> x1 = x, xd1(n, 0.0), xdd(n);
  x1[gear::airframe_z] += 0.01;
  x1[gear::steering] = 0.2;
  x1[gear::stroke] -= 0.05;
  xd1[gear::airframe_z] = 0.1;
  xd1[gear::steering] = 2.0;
  xd1[gear::stroke] = 0.4;
  for (int i = gear::n_rigid_coords; i < n; ++i) {
    const double nom = g.modal()[i - gear::n_rigid_coords].nominal;
    x1[i] += 0.5 * nom * std::sin(1.0 + i);
    xd1[i] = 20.0 * nom * std::cos(2.0 + i);
  }
  double dFy, dMz;
  mbs::SolveReport r = g.evaluate(f, x1.data(), xd1.data(), 100.0, -5.0, xdd.data(), &dFy, &dMz);
  CHECK(r.ok);
  std::printf("displaced gear: residual %.2e after %d Newton iterations\n", r.residual,
              r.iterations);
  CHECK(r.residual < 1e-10);
  Eigen::MatrixXd J, Jfd(s.n_constraints(), s.n_coordinates());
  s.constraint_jacobian(J);
  const Eigen::VectorXd q0 = s.q();
  Eigen::VectorXd fp, fm;
  for (int j = 0; j < s.n_coordinates(); ++j) {
    s.q() = q0;
    s.q()(j) += 1e-7;
    s.constraint_values(fp);
    s.q()(j) -= 2e-7;
    s.constraint_values(fm);
    Jfd.col(j) = (fp - fm) / 2e-7;
  }
  s.q() = q0;
  s.constraint_values(fp);
  const double ej = (J - Jfd).cwiseAbs().maxCoeff();
  Eigen::VectorXd nu, gamma;
  s.constraint_nu(nu);
  s.constraint_gamma(gamma);
  const double ev = (J * s.qd() - nu).cwiseAbs().maxCoeff(),
               ea = (J * s.qdd() - gamma).cwiseAbs().maxCoeff();
  std::printf("displaced gear: |Phi_q - FD| %.2e, |Phi_q qd - nu| %.2e, |Phi_q qdd - gamma| %.2e\n",
              ej, ev, ea);
  CHECK(ej < 1e-6);
  CHECK(ev < 1e-10);
  CHECK(ea < 1e-8);

  // Exact directional derivatives: at rest in equilibrium (V = 10, Fz = 20 kN) and displaced.
  check_jacobian(g, f, x, std::vector<double>(n, 0.0), 0.0, 0.0, "the static equilibrium");
  check_jacobian(g, f, x1, xd1, 100.0, -5.0, "the displaced, moving gear");

  stiffness(st);
  gear::Structure st10 = st;
  st10.normal_modes = 10;
  gear::NoseGearSystem g10(st10);
  std::printf("with 10 normal modes per body: %d coordinates (%d modal), %d independent\n",
              g10.system().n_coordinates(), g10.system().n_modal(), g10.system().n_independent());
  CHECK(g10.system().n_modal() == 29 + 40 && g10.system().n_independent() == 32 + 40);
  g10.assemble_guess(s0);
  CHECK(g10.system().check_independent(why));
  std::vector<double> x10;
  CHECK(g10.static_equilibrium(f, x10));
  const int n10 = g10.n_coords();
  std::vector<double> xd10(n10, 0.0);
  for (int i = 0; i < gear::n_rigid_coords; ++i) xd10[i] = xd1[i];
  x10[gear::steering] = 0.05;
  gear::Forces f10 = f;
  f10.V = 40.0;
  f10.Fz = 30000.0;
  check_jacobian(g10, f10, x10, xd10, 300.0, -20.0,
                 "10 normal modes, V = 40, Fz = 30 kN, steered and moving");
  stiffness(st10);
  return fmubif_test::report("mbs_nose_gear");
}
