// Small multibody models shared by the solver and derivative tests: each has velocity-dependent
// and nonlinear forces, so that every term of the derivative request (positions, velocities,
// accelerations) matters, and a state set (x, xd) away from any symmetry.
#pragma once

#include <cmath>
#include <memory>

#include "mbs/flexible/beam.hpp"
#include "mbs/flexible/craig_bampton.hpp"
#include "mbs/flexible/flexible_body.hpp"
#include "mbs/forces.hpp"
#include "mbs/joints.hpp"
#include "mbs/tire.hpp"

namespace fmubif_test {

using namespace fmubif::mbs;

inline Frame hinge_about_y(const Vec3& origin) {
  Frame f;
  f.origin = origin;
  f.axes.col(0) = Vec3(1, 0, 0);
  f.axes.col(1) = Vec3(0, 0, -1);
  f.axes.col(2) = Vec3(0, 1, 0);
  return f;
}

// Double pendulum of two 1 m links in the x-z plane, natural coordinates the two joint angles;
// gravity, a linear rotational spring-damper at the second hinge, an applied force at the tip.
struct DoublePendulum {
  CoordinateForce* spring = nullptr;
  AppliedForce* push = nullptr;
  explicit DoublePendulum(System& s) {
    Body link;
    link.mass = 1.0;
    link.inertia = Vec3(1.0 / 12, 1.0 / 12, 1e-3).asDiagonal();
    link.name = "link1";
    link.r0 = Vec3(0.1, 0, -0.5);
    const int b1 = s.add_body(link);
    link.name = "link2";
    link.mass = 0.7;
    link.r0 = Vec3(0.3, 0, -1.5);
    const int b2 = s.add_body(link);
    const Frame top = hinge_about_y(Vec3::Zero()), a1 = hinge_about_y(Vec3(0, 0, 0.5)),
                b1f = hinge_about_y(Vec3(0, 0, -0.5));
    s.add_constraint(std::make_unique<RevoluteJoint>("hinge1", ground, top, b1, a1));
    s.add_constraint(std::make_unique<RevoluteJoint>("hinge2", b1, b1f, b2, a1));
    s.add_force(std::make_unique<Gravity>(s, Vec3(0, 0, -9.81)));
    spring = &s.add_force(rotational_spring_damper(
        "elbow", b1, b1f, b2, a1, std::make_unique<LinearSpringDamper>(20.0, 0.8, 0.1)));
    push = &s.add_force(
        std::make_unique<AppliedForce>("push", b2, Vec3(0, 0, -0.5), Vec3(3.0, 0, 1.0)));
    s.add_independent(relative_rotation("theta1", ground, top, b1, a1));
    s.add_independent(relative_rotation("theta2", b1, b1f, b2, a1));
    s.assemble_initial_guess();
  }
};

// Slider-crank, free (not driven): crank angle independent; gravity along -z, a nonlinear
// damper on the crank (the shimmy damper law), a spring-damper from ground to the slider.
struct SliderCrank {
  static constexpr double r = 0.2, l = 0.6, th0 = 0.4;
  CoordinateForce* damper = nullptr;
  CoordinateForce* spring = nullptr;
  explicit SliderCrank(System& s) {
    const Vec3 tip(r * std::cos(th0), 0, -r * std::sin(th0));
    const Vec3 pin(r * std::cos(th0) + std::sqrt(l * l - r * r * std::sin(th0) * std::sin(th0)), 0,
                   0);
    const int c = s.add_body(Body{"crank", 1.0, Vec3(0.01, 0.01, 0.01).asDiagonal(), 0.5 * tip});
    const int d =
        s.add_body(Body{"rod", 2.0, Vec3(0.06, 0.06, 0.06).asDiagonal(), 0.5 * (tip + pin)});
    const int e = s.add_body(Body{"slider", 3.0, Vec3(0.1, 0.1, 0.1).asDiagonal(), pin});
    const Vec3 rc = 0.5 * tip, rr = 0.5 * (tip + pin);
    s.add_constraint(std::make_unique<RevoluteJoint>(
        "crank bearing", ground, hinge_about_y(Vec3::Zero()), c, hinge_about_y(-rc)));
    s.add_constraint(std::make_unique<SphericalJoint>("crank pin", c, tip - rc, d, tip - rr));
    const Vec3 along = (pin - tip).normalized(), normal = Vec3(0, 1, 0).cross(along);
    s.add_constraint(std::make_unique<UniversalJoint>("wrist pin", d, pin - rr, normal, e,
                                                      Vec3::Zero(), Vec3(0, 1, 0)));
    Frame guide;
    guide.axes.col(0) = Vec3(0, 1, 0);
    guide.axes.col(1) = Vec3(0, 0, 1);
    guide.axes.col(2) = Vec3(1, 0, 0);
    s.add_constraint(std::make_unique<TranslationalJoint>("slide", ground, guide, e, guide));
    s.add_force(std::make_unique<Gravity>(s, Vec3(0, 0, -9.81)));
    auto law = std::make_unique<ShimmyDamperLaw>();
    law->c1 = 0.5;
    law->c2 = 0.2;
    law->w0 = 0.5;
    damper = &s.add_force(std::make_unique<CoordinateForce>(
        "crank damper",
        relative_rotation("crank", ground, hinge_about_y(Vec3::Zero()), c, hinge_about_y(-rc)),
        std::move(law)));
    spring = &s.add_force(
        point_spring_damper("slider spring", ground, Vec3(1.2, 0, 0.1), e, Vec3::Zero(),
                            std::make_unique<LinearSpringDamper>(150.0, 2.0, 0.3)));
    s.add_independent(relative_rotation("crank angle", ground, hinge_about_y(Vec3::Zero()), c,
                                        hinge_about_y(-rc)));
    s.assemble_initial_guess();
  }
};

// A flexible pendulum: a steel tube 1 m long hinged to ground at one end (revolute about y),
// Craig-Bampton with both ends as interface nodes plus one normal mode; independent coordinates
// the hinge angle and the modal coordinates. Gravity and a lateral force at the free end.
struct FlexiblePendulum {
  int n_modes = 0;
  AppliedForce* push = nullptr;
  explicit FlexiblePendulum(System& s) {
    BeamMesh mesh;
    const Section tube = Section::tube(0.03, 0.026);
    const Material steel = Material::isotropic(2.1e11, 0.3, 7850.0);
    const int a = mesh.add_node(Vec3::Zero());
    const int b = mesh.add_line(a, Vec3(0, 0, -1.0), 6, tube, steel, Vec3::UnitX());
    mesh.add_point_mass(b, 0.5, 1e-4 * Mat3::Identity());
    const DeformationModes modes =
        deformation_modes(craig_bampton(mesh.stiffness(), mesh.mass(), node_dofs({a, b}), 1));
    auto model = make_flexible_model(mesh, modes, 0.02);
    n_modes = model->n_modes();
    Body body = make_flexible_body("beam", model);
    body.r0 = -model->frame_point(mesh.node(a));  // the hinge node at the origin
    const int k = s.add_body(body);
    const Frame top = hinge_about_y(Vec3::Zero()),
                at = hinge_about_y(model->frame_point(mesh.node(a)));
    s.add_constraint(std::make_unique<RevoluteJoint>("hinge", ground, top, k, at));
    s.add_force(std::make_unique<Gravity>(s, Vec3(0, 0, -9.81)));
    push = &s.add_force(std::make_unique<AppliedForce>(
        "side push", k, model->frame_point(mesh.node(b)), Vec3(5.0, 2.0, 0.0)));
    s.add_independent(relative_rotation("hinge angle", ground, top, k, at));
    for (int i = 0; i < n_modes; ++i)
      s.add_independent(
          std::make_unique<GeneralizedCoordinate>("eta" + std::to_string(i), s.offset(k) + 7 + i));
    s.assemble_initial_guess();
  }
};

// A castored wheel on the ground plane: a fork on a vertical cylindrical joint (height and
// steering angle), a wheel hinged to it about the fork's y axis 0.1 m behind the joint axis
// (trail), the relaxed tire between wheel and ground; independent coordinates the height, the
// steering angle and the wheel's spin angle. Gravity, a steering spring-damper, the two tire
// states (seedable) as inputs.
struct TiredWheel {
  Tire* tire = nullptr;
  explicit TiredWheel(System& s) {
    const double R = 0.3;
    Body fork{"fork", 5.0, Vec3(0.05, 0.05, 0.02).asDiagonal(), Vec3(0, 0, R + 0.1)};
    Body wheel{"wheel", 10.0, Vec3(0.2, 0.4, 0.2).asDiagonal(), Vec3(-0.1, 0, R - 0.005)};
    const int f = s.add_body(fork), w = s.add_body(wheel);
    Frame vertical;  // z up through the fork's origin
    s.add_constraint(std::make_unique<CylindricalJoint>("strut", ground, vertical, f, vertical));
    Frame axle_f = hinge_about_y(Vec3(-0.1, 0, -0.105)), axle_w = hinge_about_y(Vec3::Zero());
    s.add_constraint(std::make_unique<RevoluteJoint>("axle", f, axle_f, w, axle_w));
    s.add_force(std::make_unique<Gravity>(s, Vec3(0, 0, -9.81)));
    s.add_force(rotational_spring_damper("steering", ground, vertical, f, vertical,
                                         std::make_unique<LinearSpringDamper>(300.0, 5.0)));
    TireParameters p;
    p.radius = R, p.kz = 2e5, p.cz = 500.0, p.Cfa = 3e4, p.sigma = 0.25, p.rp = 0.03, p.mu = 0.9,
    p.Fz_peak = 3000.0;
    tire = &s.add_force(std::make_unique<Tire>("tire", w, Vec3(0, 1, 0), ground, p));
    s.add_independent(
        std::make_unique<AxialCoordinate>("height", ground, vertical, f, Vec3::Zero()));
    s.add_independent(relative_rotation("steer", ground, vertical, f, vertical));
    s.add_independent(relative_rotation("spin", f, axle_f, w, axle_w));
    s.assemble_initial_guess();
  }
};

}  // namespace fmubif_test
