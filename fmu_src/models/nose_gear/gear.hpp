// The nose landing gear as a multibody system: cylinder, piston and both torque links are
// flexible Craig-Bampton bodies in a floating frame (mbs/flexible), the rest is rigid. Topology,
// meshes and force elements on top of the mbs core; no FMI here, nose_gear.cpp exposes it.
// Coordinates, joints, meshes, forces and the hand calculations: README.md in this folder.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "mbs/coordinates.hpp"
#include "mbs/flexible/flexible_body.hpp"
#include "mbs/forces.hpp"
#include "mbs/joints.hpp"
#include "mbs/tire.hpp"

namespace fmubif::gear {

using mbs::Vec3;

// Structural parameters: changing one rebuilds the system.
struct Structure {
  double g = 9.81;
  double rake = 0.0;    // rad, strut tilted about the lateral (y) axis
  double trail = 0.10;  // m, wheel centre behind the strut axis
  double cylinder_length = 0.9, cylinder_diameter = 0.14, cylinder_wall = 0.009;
  double piston_length = 0.7, piston_diameter = 0.10, piston_wall = 0.012;
  double bearing_spacing = 0.25;  // at full extension
  // Torque links: rectangular bars, `link_width` along the hinge axis, `link_thickness` in the
  // scissor plane (the out-of-plane bending and the torsion of the links carry the yaw).
  double link_length = 0.30, link_width = 0.12, link_thickness = 0.06;
  double link_radius = 0.10;    // distance of the link hinges from the strut axis
  double link_upper_z = -0.35;  // upper hinge height in cylinder axes, from its centre
  double link_lower_z = -0.30;  // lower hinge height in piston axes, from its centre
  double steel_density = 7850.0, aluminium_density = 2700.0;
  double steel_modulus = 210e9, aluminium_modulus = 71e9;  // Young's moduli (Poisson 0.3, 0.33)
  double modal_damping = 0.02;      // damping ratio of every deformation mode ...
  double stiffness_damping = 1e-4;  // ... plus stiffness-proportional damping beta K (s)
  int normal_modes = 0;             // fixed-interface normal modes per flexible body
  double airframe_mass = 100.0;
  // The upper link's lug ring, a point mass on the cylinder.
  double collar_mass = 5.0, collar_radius = 0.09;
  double axle_mass = 10.0, axle_inertia = 0.05;
  double wheel_mass = 25.0, wheel_radius = 0.33, wheel_spin_inertia = 1.3,
         wheel_diametral_inertia = 0.7;
};

// Force parameters: may change between solves.
struct Forces {
  double damper_scale = 1.0, c1 = 2500.0, c2 = 400.0, w0 = 0.01;
  double gas_p0 = 0.48e6, gas_V0 = 3.3e-3, gas_area = 7.85e-3, gas_n = 1.3, sa_damping = 5e3;
  double tire_kz = 1e6, tire_cz = 1e3, Cfa = 2.6e5, sigma = 0.4, rp = 0.04, mu = 0.8;
  double tire_Fz_peak = 2.5e4;    // tire load of peak Cfa and sigma (0: load-independent)
  double V = 10.0, Fz = 20000.0;  // runway speed, vertical load on the airframe
};

// The first independent coordinates, in this order; the modal coordinates of the flexible bodies
// follow (cylinder, piston, upper link, lower link), then nothing else.
enum Coord { airframe_z, steering, stroke, n_rigid_coords };

enum BodyId { AIRFRAME, CYLINDER, PISTON, UPPER_LINK, LOWER_LINK, AXLE, WHEEL, RUNWAY, n_body_ids };

// What the gear reports of its solved configuration (the FMU's outputs besides two states):
// the torsion (piston bottom relative to cylinder top about the strut axis), the bending of the
// strut (the piston's axis at its bottom node relative to the airframe's strut axis), lateral
// and fore-aft, the tire's applied side force and aligning moment, its vertical force,
// cornering stiffness and relaxation length at that load, and the shock absorber force.
enum Measure {
  TORSION,
  BENDING_LATERAL,
  BENDING_FORE_AFT,
  TIRE_FY,
  TIRE_MZ,
  TIRE_FZ,
  TIRE_CFA,
  TIRE_SIGMA,
  SHOCK_FORCE,
  n_measures
};

struct Masses {
  double cylinder, piston, link;
};
Masses masses(const Structure& s);
// Load on the gas spring at rest: Fz + g (airframe + cylinder + collar + one link).
double gas_spring_load(const Structure& s, const Forces& f);
// Static stroke from the gas law: p0 A (V0/(V0 - A s))^n = gas_spring_load.
double static_stroke(const Structure& s, const Forces& f);
// Airframe height for a given stroke with the tire deflected by its static load.
double static_height(const Structure& s, const Forces& f, double stroke);

// One modal independent coordinate (named "cylinder.eta[1]" etc. in the System, in the order of x).
struct ModalInfo {
  int body;        // BodyId
  int mode;        // 0-based
  double omega;    // rad/s, of the body alone with its Craig-Bampton basis (free-free)
  double nominal;  // the modal coordinate that moves a node by 1 mm (or turns it by 0.01 rad)
};

class NoseGearSystem {
 public:
  // Throws std::invalid_argument when the structure does not fit the meshes (see README).
  explicit NoseGearSystem(const Structure& s);
  mbs::System& system() { return sys_; }
  const mbs::System& system() const { return sys_; }
  int n_coords() const { return sys_.n_independent(); }
  const std::vector<ModalInfo>& modal() const { return modal_; }  // x[n_rigid_coords + i]
  // Initial guess of q for the given stroke, all angles and deformations zero.
  void assemble_guess(double stroke);
  // One derivative request: x, xd (n_coords() each) and the two tire states in; xdd and the tire
  // states' rates out.
  mbs::SolveReport evaluate(const Forces& f, const double* x, const double* xd, double Fy_state,
                            double Mz_state, double* xdd, double* dFy, double* dMz);
  // Right after a successful evaluate(): the exact J = d(der(x), der(xd), der(Fy), der(Mz),
  // measures) / d(x, xd, Fy_state, Mz_state, V, Fz), (2n+2+n_measures) x (2n+4), from
  // System::solve_tangents in passes of at most mbs::kLanes directions. False (with why) if a
  // tangent solve fails.
  bool jacobian(Eigen::MatrixXd& J, std::string& why);
  // The static equilibrium at rest with no tire side force (Newton on xdd(x) = 0 with a
  // finite-difference Jacobian; an empty x starts from the hand-calculated stroke and height with
  // no deformation): the FMU's start values. With `held` >= 0 that coordinate keeps its value and
  // its equation is dropped (its reaction balances). False unless max |xdd| < 1e-9.
  bool static_equilibrium(const Forces& f, std::vector<double>& x, int held = -1);
  const mbs::Tire& tire() const { return *tire_; }
  // A measure at the solved configuration (after evaluate).
  double measure(Measure m);

 private:
  // Its tangents in the lanes of the last System::solve_tangents.
  mbs::Lanes measure_tangent(Measure m) const;
  // The constructor's steps, in this order: mesh and reduce the flexible members (throws when the
  // structure does not fit), then add bodies, joints, independent coordinates, the measured
  // angles, and the force elements.
  struct Members;
  Members reduce_members() const;
  void add_bodies(const Members& m);
  void add_joints(const Members& m);
  void add_independent_coordinates(const Members& m);
  void add_measures(const Members& m);
  void add_forces(const Members& m);
  // Steering angle and stroke: independent coordinates, and what the damper and the shock
  // absorber act along.
  std::unique_ptr<mbs::Coordinate> steering_angle(const Members& m, const char* name) const;
  std::unique_ptr<mbs::Coordinate> stroke_coordinate(const Members& m, const char* name) const;

  Structure s_;
  mbs::System sys_;
  std::vector<ModalInfo> modal_;
  Vec3 frame_origin_[n_body_ids];  // mesh coordinates of each flexible body's frame origin
  mbs::Driver* runway_drive_ = nullptr;
  mbs::AppliedForce* load_ = nullptr;
  mbs::CoordinateForce *damper_ = nullptr, *shock_ = nullptr;
  mbs::SpinningRotor* rotor_ = nullptr;
  mbs::Tire* tire_ = nullptr;
  std::unique_ptr<mbs::Coordinate> torsion_, bending_lateral_, bending_fore_aft_;
};

}  // namespace fmubif::gear
