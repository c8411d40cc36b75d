// A flexible body in the floating frame of reference: an L-shaped polymer tube frame (two
// arms, 13 beam elements), Craig-Bampton with the two arm ends as interface nodes and 2 normal
// modes, rigid modes removed (8 modal coordinates).
//  - The mass matrix is symmetric positive definite and T = 1/2 qd^T M qd (1e-12); undeformed
//    and not vibrating, T and the angular momentum are the rigid body's (1e-12).
//  - Gravity at the centre of mass equals the node weights at the deformed nodes (1e-10).
//  - The quadratic-velocity forces equal -Mdot qd + dT/dq by central differences (1e-6: the
//    differences' truncation error), at a random deformed, spinning state.
//  - Joints at flexible nodes (revolute to a rigid body, spherical, point-on-line and universal
//    to ground, point-on-curve along the deformed arm) have Jacobian and gamma equal to central
//    differences, modal columns included (1e-6); the point-on-curve curve passes through the
//    deformed nodes.
//  - Free spinning, no forces, for 5 s (CVODE BDF, rtol 1e-11): energy T + 1/2 eta^T K eta and
//    angular momentum conserved to 1e-6 relative (the discretised equations conserve them
//    exactly; what remains is the integrator's error).
#include <cmath>
#include <cstdio>
#include <random>

#include <Eigen/Eigenvalues>

#include "check.hpp"
#include "mbs/flexible/beam.hpp"
#include "mbs/flexible/craig_bampton.hpp"
#include "mbs/flexible/flexible_body.hpp"
#include "mbs/forces.hpp"
#include "mbs/joints.hpp"
#include "mbs/sundials.hpp"

using namespace fmubif::mbs;

namespace {

std::mt19937 rng(7);
double uni() { return std::uniform_real_distribution<double>(-1.0, 1.0)(rng); }

struct Frame3 {
  std::shared_ptr<const FlexibleModel> model;
  int corner = 0, end1 = 0, end2 = 0;  // the first arm is nodes end1 = 0 .. corner = 8, along x
  Vec3 x_corner, x_end1, x_end2;       // mesh coordinates
};

Frame3 l_frame(int normal_modes) {
  BeamMesh mesh;
  const Section tube = Section::tube(0.02, 0.017);
  // A soft polymer: the elastic frequencies stay within a decade of the spin, so the 5 s
  // integration takes few enough steps and the frame deforms visibly.
  const Material polymer = Material::isotropic(5.0e8, 0.4, 1200.0);
  Frame3 f;
  f.end1 = mesh.add_node(Vec3::Zero());
  f.corner = mesh.add_line(f.end1, Vec3(0.8, 0, 0), 8, tube, polymer);
  f.end2 = mesh.add_line(f.corner, Vec3(0.8, 0.5, 0), 5, tube, polymer);
  mesh.add_point_mass(f.end2, 0.3, 1e-4 * Mat3::Identity());  // a fitting at the end
  const DeformationModes modes = deformation_modes(
      craig_bampton(mesh.stiffness(), mesh.mass(), node_dofs({f.end1, f.end2}), normal_modes));
  std::printf("L frame: %d nodes, %d modal coordinates, elastic frequencies %.1f .. %.1f Hz\n",
              mesh.n_nodes(), static_cast<int>(modes.omega2.size()),
              std::sqrt(modes.omega2(0)) / (2 * M_PI),
              std::sqrt(modes.omega2.maxCoeff()) / (2 * M_PI));
  f.model = make_flexible_model(mesh, modes, 0.0);
  f.x_corner = mesh.node(f.corner);
  f.x_end1 = mesh.node(f.end1);
  f.x_end2 = mesh.node(f.end2);
  return f;
}

// The first arm's axis as a curve: frame at end1 with z along the arm.
Frame arm(const Frame3& f) {
  Frame a;
  a.origin = f.model->frame_point(f.x_end1);
  a.axes << 0, 0, 1, 1, 0, 0, 0, 1, 0;  // x, y, z = global y, z, x
  return a;
}
std::vector<int> arm_nodes(const Frame3& f) {
  std::vector<int> n;
  for (int i = f.end1; i <= f.corner; ++i) n.push_back(i);
  return n;
}

Body flexible(const Frame3& f) { return make_flexible_body("frame", f.model); }

void randomise(System& s) {
  s.assemble_initial_guess();
  for (int i = 0; i < s.n_coordinates(); ++i) {
    s.q()(i) = uni();
    s.qd()(i) = uni();
  }
  for (int b = 0; b < s.n_bodies(); ++b) {
    const int o = s.offset(b);
    s.q().segment<4>(o + 3).normalize();
    for (int i = o + 7; i < o + 7 + (s.body(b).flexible ? s.body(b).flexible->n_modes() : 0); ++i)
      s.q()(i) *= 0.05;
  }
}

double max_rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

void mass_and_quadratic_velocity(const Frame3& f) {
  System s;
  s.add_body(flexible(f));
  randomise(s);
  const Eigen::MatrixXd M = s.mass_matrix();
  const double sym = max_rel(M, M.transpose());
  const double pd =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(M, Eigen::EigenvaluesOnly).eigenvalues()(0);
  const double T = s.kinetic_energy(), Tm = 0.5 * s.qd().dot(M * s.qd());
  std::printf(
      "mass matrix: asymmetry %.1e, smallest eigenvalue %.3e, |T - qd^T M qd / 2| / T %.1e\n", sym,
      pd, std::fabs(T - Tm) / T);
  CHECK(sym < 1e-12 && pd > 0 && std::fabs(T - Tm) < 1e-12 * T);
  // Undeformed and not vibrating, it moves as the rigid body of the same mass and inertia.
  System r;
  const Body flex = s.body(0);
  Body rigid;
  rigid.mass = flex.mass;
  rigid.inertia = flex.inertia;
  r.add_body(rigid);
  r.assemble_initial_guess();
  r.q() = s.q().head(7);
  s.q().tail(f.model->n_modes()).setZero();
  s.qd().tail(f.model->n_modes()).setZero();
  const Vec4 p = s.q().segment<4>(3);
  // Tangent to |p| = 1 (the two T differ off it)
  s.qd().segment<4>(3) -= p * p.dot(s.qd().segment<4>(3));
  r.qd() = s.qd().head(7);
  const double Tr = r.kinetic_energy(), Tf = s.kinetic_energy();
  const double Hd =
      (r.angular_momentum() - s.angular_momentum()).norm() / r.angular_momentum().norm();
  std::printf("undeformed: T %.12f J vs rigid %.12f J, angular momenta differ by %.1e relative\n",
              Tf, Tr, Hd);
  CHECK(std::fabs(Tf - Tr) < 1e-12 * Tr && Hd < 1e-12);
  // Gravity at the frame origin equals the sum of the node weights at their deformed places:
  // the modes leave the centre of mass where it is.
  randomise(s);
  const Vec3 g(0.3, -1.0, -9.81);
  s.add_force(std::make_unique<Gravity>(s, g));
  s.update_kinematics();
  const Eigen::VectorXd Qg = s.applied_forces();
  Eigen::VectorXd Qn = Eigen::VectorXd::Zero(s.n_coordinates());
  GeneralizedForces nodes(Qn, s.update_kinematics());
  for (std::size_t n = 0; n < f.model->m.size(); ++n)
    nodes.add_force(s.update_kinematics(), 0, f.model->shapes.s[n], f.model->m[n] * g);
  const Eigen::VectorXd eta = s.q().tail(f.model->n_modes()),
                        etad = s.qd().tail(f.model->n_modes());
  // applied_forces includes the elastic force.
  Qn.tail(f.model->n_modes()) -= f.model->K * eta + f.model->D * etad;
  const double eg = max_rel(Qg, Qn);
  std::printf("gravity at the centre of mass vs node weights at the deformed nodes: %.1e\n", eg);
  CHECK(eg < 1e-10);
  // Lagrange: Q_v = -Mdot qd + dT/dq.
  const Eigen::VectorXd q0 = s.q(), qd = s.qd();
  const double eps = 1e-6;
  s.q() = q0 + eps * qd;
  const Eigen::MatrixXd Mp = s.mass_matrix();
  s.q() = q0 - eps * qd;
  const Eigen::MatrixXd Mm = s.mass_matrix();
  Eigen::VectorXd dT(s.n_coordinates());
  for (int i = 0; i < s.n_coordinates(); ++i) {
    s.q() = q0;
    s.q()(i) += eps;
    const double Tp = s.kinetic_energy();
    s.q()(i) -= 2 * eps;
    dT(i) = (Tp - s.kinetic_energy()) / (2 * eps);
  }
  s.q() = q0;
  const Eigen::VectorXd Qv_fd = -(Mp - Mm) / (2 * eps) * qd + dT,
                        Qv = s.quadratic_velocity_forces();
  const double e = max_rel(Qv, Qv_fd);
  std::printf("quadratic-velocity forces vs central differences of the Lagrangian: %.2e\n", e);
  CHECK(e < 1e-6);
}

void joints_at_nodes(const Frame3& f) {
  System s;
  const int fb = s.add_body(flexible(f));
  Body link;
  link.name = "link";
  link.mass = 1.0;
  link.inertia = 0.01 * Mat3::Identity();
  const int rb = s.add_body(link);
  Frame at_corner, on_link;
  at_corner.origin = f.model->frame_point(f.x_corner);
  at_corner.axes = Eigen::AngleAxisd(0.4, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  on_link.origin = Vec3(0.1, 0.0, 0.0);
  Frame ground_line;
  ground_line.origin = Vec3(0.2, 0.1, -0.3);
  s.add_constraint(std::make_unique<RevoluteJoint>("hinge", fb, at_corner, rb, on_link));
  s.add_constraint(std::make_unique<SphericalJoint>("ball", ground, Vec3(0.1, 0.2, 0.3), fb,
                                                    f.model->frame_point(f.x_end1)));
  s.add_constraint(std::make_unique<PointOnLine>("bearing", fb, f.model->frame_point(f.x_end2),
                                                 ground, ground_line));
  s.add_constraint(std::make_unique<UniversalJoint>("cardan", ground, Vec3(0, 0, 1), Vec3(1, 0, 0),
                                                    fb, f.model->frame_point(f.x_end2),
                                                    Vec3(0, 1, 0)));
  s.add_constraint(
      std::make_unique<PointOnCurve>("sleeve", rb, Vec3(0, 0.05, 0), fb, arm(f), arm_nodes(f)));
  randomise(s);
  Eigen::MatrixXd J, Jp, Jm, Jfd(s.n_constraints(), s.n_coordinates());
  Eigen::VectorXd gamma, fp, fm;
  s.constraint_jacobian(J);
  s.constraint_gamma(gamma);
  const Eigen::VectorXd q0 = s.q(), qd = s.qd();
  const double eps = 1e-6;
  for (int j = 0; j < s.n_coordinates(); ++j) {
    s.q() = q0;
    s.q()(j) += eps;
    s.constraint_values(fp);
    s.q()(j) -= 2 * eps;
    s.constraint_values(fm);
    Jfd.col(j) = (fp - fm) / (2 * eps);
  }
  s.q() = q0 + eps * qd;
  s.constraint_jacobian(Jp);
  s.q() = q0 - eps * qd;
  s.constraint_jacobian(Jm);
  s.q() = q0;
  const Eigen::VectorXd h_fd = (Jp - Jm) / (2 * eps) * qd;
  const double ej = max_rel(J, Jfd), eg = max_rel(-gamma, h_fd);
  const double modal = J.block(0, 7, J.rows(), f.model->n_modes()).cwiseAbs().maxCoeff();
  std::printf(
      "joints at flexible nodes: |Phi_q - FD| %.2e, |gamma + h_FD| %.2e, largest modal column "
      "entry %.2e\n",
      ej, eg, modal);
  CHECK(ej < 1e-6 && eg < 1e-6 && modal > 1e-3);
}

// The curve of PointOnCurve passes through the deformed nodes: a ground point at node 3's
// transverse deformed position satisfies it (1e-12), and one beside it does not.
void curve_through_nodes(const Frame3& f) {
  System s;
  const int fb = s.add_body(flexible(f));
  randomise(s);
  const Frame a = arm(f);
  const BodyState& st = s.update_kinematics()(fb);
  const int node = 3;
  Vec3 u = st.shapes->Phi[node] * st.eta;
  u -= a.z() * a.z().dot(u);  // transverse part only: the projection fixes the axial place
  const Vec3 P = st.r + st.A * (st.shapes->s[node] + u);
  auto residual = [&](const Vec3& x) {
    System t;
    t.add_body(flexible(f));
    t.add_constraint(std::make_unique<PointOnCurve>("sleeve", ground, x, 0, a, arm_nodes(f)));
    t.assemble_initial_guess();
    t.q() = s.q();
    Eigen::VectorXd phi;
    t.constraint_values(phi);
    return phi.head(2).cwiseAbs().maxCoeff();
  };
  const double on = residual(P), off = residual(P + 1e-3 * (st.A * a.x()));
  std::printf("point on the deformed curve at node %d: residual %.1e (1 mm beside it: %.1e)\n",
              node, on, off);
  CHECK(on < 1e-12 && off > 0.9e-3);
}

void free_spin(const Frame3& f) {
  System s;
  s.add_body(flexible(f));
  s.assemble_initial_guess();
  const int n = s.n_coordinates(), ne = f.model->n_modes();
  const Vec3 omega(1.0, -2.0, 6.0);  // rad/s, global; not about a principal axis: the frame tumbles
  s.qd().segment<4>(3) = 0.5 * E_of(s.q().segment<4>(3)).transpose() * omega;
  s.qd()(7) = 0.02;  // and vibrates in its first mode
  auto energy = [&] { return s.kinetic_energy() + s.strain_energy(); };
  const double E0 = energy();
  const Vec3 H0 = s.angular_momentum();
  auto rhs = [&](double, const Eigen::VectorXd& y, Eigen::VectorXd& yd) {
    s.q() = y.head(n);
    s.qd() = y.tail(n);
    Eigen::VectorXd xdd;
    if (!s.solve_accelerations(xdd).ok) return false;
    yd.resize(2 * n);
    yd << y.tail(n), s.qdd();
    return true;
  };
  Eigen::VectorXd y0(2 * n);
  y0 << s.q(), s.qd();
  Cvode cv(rhs, 0.0, y0, 1e-10, 1e-12);
  double dE = 0.0, dH = 0.0, dp = 0.0, eta_max = 0.0;
  for (int k = 1; k <= 50; ++k) {
    const Eigen::VectorXd y = cv.advance(0.1 * k);
    s.q() = y.head(n);
    s.qd() = y.tail(n);
    dE = std::max(dE, std::fabs(energy() - E0) / E0);
    dH = std::max(dH, (s.angular_momentum() - H0).norm() / H0.norm());
    dp = std::max(dp, std::fabs(s.q().segment<4>(3).norm() - 1.0));
    eta_max = std::max(eta_max, s.q().tail(ne).cwiseAbs().maxCoeff());
  }
  std::printf(
      "free spin over 5 s: E0 %.6f J, |H0| %.6f N m s; max relative drift: energy %.2e, angular "
      "momentum %.2e; | |p| - 1 | %.1e; max |eta| %.2e; %ld steps\n",
      E0, H0.norm(), dE, dH, dp, eta_max, cv.steps());
  CHECK(dE < 1e-6);
  CHECK(dH < 1e-6);
}

}  // namespace

int main() {
  const Frame3 f = l_frame(2);
  CHECK(f.model->n_modes() == 8);
  mass_and_quadratic_velocity(f);
  joints_at_nodes(f);
  curve_through_nodes(f);
  free_spin(f);
  return fmubif_test::report("mbs_flexible_body");
}
