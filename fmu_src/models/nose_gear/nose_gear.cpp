// NoseGear: the nose landing gear of the study (flexible cylinder, piston and torque links) as an
// FMI 2.0 Model Exchange FMU. The variable tables below are the interface; gear.cpp is the
// mechanism; README.md documents coordinates, joints, meshes, forces and the hand calculations.
//
// FMI 2.0 fixes the number of states in modelDescription.xml, so the number of fixed-interface
// normal modes per flexible body is a compile definition: NoseGear.fmu has 0 (the study model),
// NoseGearModes10.fmu 10 (the comparison); the count is the constant `n_normal_modes`.
#include <cmath>
#include <cstdio>
#include <iterator>
#include <stdexcept>
#include <string>

#include "fmi2/model.hpp"
#include "models/nose_gear/gear.hpp"

#ifndef FMUBIF_NOSE_GEAR_NORMAL_MODES
#define FMUBIF_NOSE_GEAR_NORMAL_MODES 0
#endif
#ifndef FMUBIF_NOSE_GEAR_IDENTIFIER
#define FMUBIF_NOSE_GEAR_IDENTIFIER "NoseGear"
#endif

namespace fmubif {
namespace {

using gear::Forces;
using gear::Structure;

constexpr int kNormalModes = FMUBIF_NOSE_GEAR_NORMAL_MODES;

// One row per input or parameter: the member of Forces or Structure that its value sets (the
// member's default is its start value) and what modelDescription.xml says of it.
template <class Group>
struct Row {
  const char* name;
  double Group::*member;
  const char* unit;
  const char* description;
  double min = -1e300, max = 1e300;
};

// The value references follow the tables: inputs, tunable parameters, fixed parameters, outputs.

// The inputs V and Fz, in the order of NoseGearSystem::jacobian's last two columns.
constexpr Row<Forces> kInputs[] = {
    {"V", &Forces::V, "m/s",
     "runway speed (forward speed of the aircraft; 0 is regular, see README)", 0.0, 200.0},
    {"Fz", &Forces::Fz, "N", "vertical load on the airframe (applied force, downwards)", 0.0, 2e5},
};

constexpr Row<Forces> kTunable[] = {
    {"damper_scale", &Forces::damper_scale, "1",
     "shimmy damper curve factor (1 nominal, 0.03 leaking)", 0.0},
    {"damper_c1", &Forces::c1, "N.m.s/rad", "shimmy damper linear coefficient", 0.0},
    {"damper_c2", &Forces::c2, "N.m.s2/rad2", "shimmy damper quadratic coefficient", 0.0},
    {"damper_w0", &Forces::w0, "rad/s", "smoothing rate of |w| in the damper (sqrt(w^2+w0^2)-w0)",
     1e-9},
    {"gas_p0", &Forces::gas_p0, "Pa", "shock absorber gas precharge pressure", 1.0},
    {"gas_V0", &Forces::gas_V0, "m3", "shock absorber precharge gas volume", 1e-9},
    {"gas_area", &Forces::gas_area, "m2", "shock absorber piston area", 1e-9},
    {"gas_n", &Forces::gas_n, "1", "polytropic exponent", 1.0, 2.0},
    {"shock_damping", &Forces::sa_damping, "N.s/m", "shock absorber linear damping", 0.0},
    {"tire_kz", &Forces::tire_kz, "N/m", "tire vertical stiffness", 1.0},
    {"tire_cz", &Forces::tire_cz, "N.s/m", "tire vertical damping", 0.0},
    {"Cfa", &Forces::Cfa, "N/rad", "tire cornering stiffness", 0.0},
    {"sigma", &Forces::sigma, "m", "tire relaxation length", 1e-6},
    {"rp", &Forces::rp, "m", "pneumatic trail (positive at small slip)", 0.0},
    {"mu", &Forces::mu, "1", "tire friction coefficient", 1e-6},
    {"tire_Fz_peak", &Forces::tire_Fz_peak, "N",
     "tire load at which Cfa and sigma peak: both scale with sin(2 atan(Fz/tire_Fz_peak)); "
     "0: load-independent",
     0.0},
};

constexpr Row<Structure> kFixed[] = {
    {"g", &Structure::g, "m/s2", "gravitational acceleration", 0.0},
    {"rake", &Structure::rake, "rad", "rake angle: strut tilted about the lateral axis", -0.5, 0.5},
    {"trail", &Structure::trail, "m", "mechanical trail (wheel centre behind the strut axis)", 0.0},
    {"cylinder_length", &Structure::cylinder_length, "m", "cylinder length", 1e-3},
    {"cylinder_diameter", &Structure::cylinder_diameter, "m", "cylinder outer diameter", 1e-3},
    {"cylinder_wall", &Structure::cylinder_wall, "m", "cylinder wall thickness", 1e-4},
    {"piston_length", &Structure::piston_length, "m", "piston length", 1e-3},
    {"piston_diameter", &Structure::piston_diameter, "m", "piston outer diameter", 1e-3},
    {"piston_wall", &Structure::piston_wall, "m", "piston wall thickness", 1e-4},
    {"bearing_spacing", &Structure::bearing_spacing, "m",
     "distance between the two bearings at full extension", 1e-3},
    {"link_length", &Structure::link_length, "m", "length of each torque link", 1e-3},
    {"link_width", &Structure::link_width, "m", "torque link section width, along the hinge axis",
     1e-4},
    {"link_thickness", &Structure::link_thickness, "m",
     "torque link section thickness, in the scissor plane", 1e-4},
    {"link_radius", &Structure::link_radius, "m",
     "distance of the torque-link hinges from the strut axis", 1e-3},
    {"link_upper_z", &Structure::link_upper_z, "m",
     "upper link hinge (lug) position along the cylinder, from its centre"},
    {"link_lower_z", &Structure::link_lower_z, "m",
     "lower link hinge position along the piston, from its centre"},
    {"steel_density", &Structure::steel_density, "kg/m3", "density of cylinder and piston", 1.0},
    {"aluminium_density", &Structure::aluminium_density, "kg/m3", "density of the torque links",
     1.0},
    {"steel_modulus", &Structure::steel_modulus, "Pa",
     "Young's modulus of cylinder and piston (Poisson's ratio 0.3)", 1e6},
    {"aluminium_modulus", &Structure::aluminium_modulus, "Pa",
     "Young's modulus of the torque links (Poisson's ratio 0.33)", 1e6},
    {"modal_damping", &Structure::modal_damping, "1",
     "damping ratio of every deformation mode of the flexible bodies", 0.0, 1.0},
    {"stiffness_damping", &Structure::stiffness_damping, "s",
     "stiffness-proportional (Rayleigh) damping of the deformation modes: "
     "D = 2 zeta omega + beta K",
     0.0},
    {"airframe_mass", &Structure::airframe_mass, "kg",
     "mass of the airframe on its vertical slider", 1e-3},
    {"collar_mass", &Structure::collar_mass, "kg",
     "mass of the torque-link collar (a ring on the cylinder at the upper link's lug, "
     "a point mass of its mesh)",
     1e-6},
    {"collar_radius", &Structure::collar_radius, "m", "radius of the collar ring", 1e-6},
    {"axle_mass", &Structure::axle_mass, "kg", "mass of the axle (centre half-way to the wheel)",
     1e-6},
    {"axle_inertia", &Structure::axle_inertia, "kg.m2",
     "axle moment of inertia about each axis at its centre", 1e-9},
    {"wheel_mass", &Structure::wheel_mass, "kg", "wheel mass", 1e-6},
    {"wheel_radius", &Structure::wheel_radius, "m", "wheel (tire) unloaded radius", 1e-3},
    {"wheel_spin_inertia", &Structure::wheel_spin_inertia, "kg.m2", "wheel spin inertia", 0.0},
    {"wheel_diametral_inertia", &Structure::wheel_diametral_inertia, "kg.m2",
     "wheel diametral inertia", 1e-9},
};

// One row per output: a measure of the solved mechanism, or (measure kState) a state repeated.
constexpr gear::Measure kState = gear::n_measures;
struct Output {
  const char* name;
  const char* unit;
  const char* description;
  gear::Measure measure;
  int state = -1;  // gear::Coord
};

constexpr Output kOutputs[] = {
    {"out_steering_angle", "rad", "steering angle (cylinder in the housing)", kState,
     gear::steering},
    {"out_piston_yaw", "rad",
     "torsion of the gear: the piston's bottom node relative to the cylinder's top node "
     "about the strut axis",
     gear::TORSION},
    {"out_stroke", "m", "shock absorber stroke", kState, gear::stroke},
    {"out_strut_bending", "rad",
     "lateral bending: the strut axis at the piston's bottom node about the airframe x axis",
     gear::BENDING_LATERAL},
    {"out_strut_bending_fore_aft", "rad",
     "fore-aft bending: the strut axis at the piston's bottom node about the airframe y axis, "
     "forward positive",
     gear::BENDING_FORE_AFT},
    {"out_tire_Fy", "N", "tire side force applied (after the friction limit)", gear::TIRE_FY},
    {"out_tire_Mz", "N.m", "tire aligning moment applied (after the friction limit)",
     gear::TIRE_MZ},
    {"out_tire_Fz", "N", "tire vertical force", gear::TIRE_FZ},
    {"out_tire_Cfa", "N/rad", "tire cornering stiffness at the current tire load", gear::TIRE_CFA},
    {"out_tire_sigma", "m", "tire relaxation length at the current tire load", gear::TIRE_SIGMA},
    {"out_shock_force", "N", "shock absorber force", gear::SHOCK_FORCE},
};

constexpr unsigned kFirstTunable = std::size(kInputs);
constexpr unsigned kFirstFixed = kFirstTunable + std::size(kTunable);
constexpr unsigned kFirstOutput = kFirstFixed + std::size(kFixed);

// After the outputs: the solver's diagnostics, the sizes; then the states (their number depends
// on the modal coordinates): x[0..N), xd[0..N), the two tire states, and the 2N+2 derivatives.
enum Vr : unsigned {
  d_residual = kFirstOutput + std::size(kOutputs),
  d_iterations,
  n_bodies,
  n_coordinates,
  n_constraints,
  n_independent,
  n_states,
  n_modal,
  n_normal,
  state_base
};

// The variables of one table, from value reference `first` on.
template <class Group, std::size_t n>
void add_parameters(std::vector<Variable>& v, unsigned first, const Row<Group> (&rows)[n],
                    const Group& defaults, Variability variability) {
  for (std::size_t i = 0; i < n; ++i) {
    const Row<Group>& r = rows[i];
    v[first + i] =
        parameter(r.name, defaults.*r.member, r.unit, r.description, variability, r.min, r.max);
  }
}

// The members that one table sets, from the values at `first` on.
template <class Group, std::size_t n>
void read(const std::vector<double>& v, unsigned first, const Row<Group> (&rows)[n], Group& g) {
  for (std::size_t i = 0; i < n; ++i) g.*rows[i].member = v[first + i];
}

Structure structure_of(const std::vector<double>& v) {
  Structure s;
  read(v, kFirstFixed, kFixed, s);
  s.normal_modes = kNormalModes;
  return s;
}

Forces forces_of(const std::vector<double>& v) {
  Forces f;
  read(v, 0, kInputs, f);
  read(v, kFirstTunable, kTunable, f);
  return f;
}

ModelSpec make_spec() {
  ModelSpec s;
  s.model_name = FMUBIF_NOSE_GEAR_IDENTIFIER;
  s.model_identifier = FMUBIF_NOSE_GEAR_IDENTIFIER;
  s.description =
      "Nose landing gear (flexible cylinder, piston and torque links: Craig-Bampton bodies with " +
      std::to_string(kNormalModes) +
      " normal modes each) rolling on a runway at speed V under load Fz";
  s.stop_time = 2.0;
  // Exact: NoseGearSystem::jacobian (of derivatives and outputs w.r.t. states, V, Fz)
  s.provides_directional_derivative = true;
  std::vector<Variable>& v = s.variables;
  Structure st;
  st.normal_modes = kNormalModes;
  const Forces fo;
  gear::NoseGearSystem g(st);
  const mbs::System& sys = g.system();
  const unsigned N = g.n_coords();
  // Start values: the static equilibrium at the default load, deformations included.
  std::vector<double> x0;
  if (!g.static_equilibrium(fo, x0))
    throw std::runtime_error("NoseGear: no static equilibrium at the default load");
  v.resize(state_base + 4 * N + 4);
  const unsigned X = state_base, XD = X + N, TIRE = X + 2 * N, DER = TIRE + 2;
  v[X + gear::airframe_z] = state("airframe_z", x0[gear::airframe_z], "m",
                                  "height of the airframe (housing joint) above the runway", 1.0);
  v[X + gear::steering] =
      state("steering_angle", 0.0, "rad",
            "rotation of the cylinder (its top node) in the housing about the strut axis", 1e-2);
  v[X + gear::stroke] = state("stroke", x0[gear::stroke], "m",
                              "shock absorber stroke (compression from full extension)", 0.1);
  v[XD + gear::airframe_z] =
      state("airframe_z_rate", 0.0, "m/s", "vertical velocity of the airframe", 0.1);
  v[XD + gear::steering] =
      state("steering_rate", 0.0, "rad/s", "steering rate (shimmy damper rate)", 0.1);
  v[XD + gear::stroke] = state("stroke_rate", 0.0, "m/s", "stroke rate", 0.1);
  std::vector<std::string> units = {"m/s", "rad/s", "m/s"}, rate_units = {"m/s2", "rad/s2", "m/s2"};
  // Modal coordinates: mass-normalised (unit sqrt(kg).m); nominal = the value that moves the
  // body's farthest-moving node by 1 mm, and a 100 rad/s vibration of it for the rate.
  for (unsigned i = 0; i < g.modal().size(); ++i) {
    const gear::ModalInfo& m = g.modal()[i];
    const std::string name = sys.independent(gear::n_rigid_coords + i).name();  // "piston.eta[3]"
    const std::string body = name.substr(0, name.find('.')), index = name.substr(name.find('['));
    char what[200];
    std::snprintf(what, sizeof what,
                  "modal coordinate %d of the %s (its deformation mode %d, %.0f Hz on its own)",
                  m.mode + 1, body.c_str(), m.mode + 1, m.omega / (2 * M_PI));
    v[X + gear::n_rigid_coords + i] =
        state(name, x0[gear::n_rigid_coords + i], "", what, m.nominal);
    v[XD + gear::n_rigid_coords + i] = state(body + ".eta_rate" + index, 0.0, "1/s",
                                             std::string("rate of ") + name, 100 * m.nominal);
    units.push_back("1/s");
    rate_units.push_back("1/s2");
  }
  v[TIRE] = state("tire_Fy_lag", 0.0, "N",
                  "relaxed tire side force (state, before the friction limit)", 1000.0);
  v[TIRE + 1] = state("tire_Mz_lag", 0.0, "N.m",
                      "relaxed tire aligning moment (state, before the friction limit)", 100.0);
  units.insert(units.end(), rate_units.begin(), rate_units.end());
  units.push_back("N/s");
  units.push_back("N.m/s");
  for (unsigned i = 0; i < 2 * N + 2; ++i)
    v[DER + i] = derivative("der(" + v[X + i].name + ")", X + i, units[i]);
  for (unsigned i = 0; i < std::size(kInputs); ++i) {
    const Row<Forces>& r = kInputs[i];
    v[i] = input(r.name, fo.*r.member, r.unit, r.description, r.min, r.max);
  }
  add_parameters(v, kFirstTunable, kTunable, fo, Variability::tunable);
  add_parameters(v, kFirstFixed, kFixed, st, Variability::fixed);
  for (unsigned i = 0; i < std::size(kOutputs); ++i) {
    const Output& o = kOutputs[i];
    v[kFirstOutput + i] = output(o.name, o.unit, o.description);
  }
  // The solver's diagnostics depend on the warm start, not only on states and inputs: no outputs.
  v[d_residual] = diagnostic("out_max_constraint_residual", "1",
                             "max |Phi| after the last position solve (m or dimensionless)");
  v[d_iterations] =
      diagnostic("out_newton_iterations", "1", "Newton iterations of the last position solve");
  v[n_bodies] = constant_output("size_bodies", sys.n_bodies(), "number of bodies");
  v[n_coordinates] =
      constant_output("size_coordinates", sys.n_coordinates(),
                      "number of generalized coordinates (7 per body plus the modal ones)");
  v[n_constraints] = constant_output("size_constraints", sys.n_constraints(),
                                     "number of constraint equations, normalisation included");
  v[n_independent] = constant_output("size_independent_coordinates", sys.n_independent(),
                                     "number of independent coordinates");
  v[n_states] = constant_output("size_independent_states", 2 * sys.n_independent() + 2,
                                "number of continuous states");
  v[n_modal] = constant_output("size_modal_coordinates", sys.n_modal(),
                               "number of modal coordinates of the flexible bodies");
  v[n_normal] = constant_output("n_normal_modes", kNormalModes,
                                "fixed-interface normal modes per flexible body (Craig-Bampton)");
  return s;
}

class NoseGear : public Model {
 public:
  explicit NoseGear(const ModelSpec& spec)
      : Model(spec), n_((spec.variables.size() - state_base - 4) / 4) {}

  bool evaluate(Log& log) override {
    if (!build(log)) return false;
    const Forces f = forces_of(values_);
    const unsigned N = n_, X = state_base, XD = X + N, TIRE = X + 2 * N, DER = TIRE + 2;
    const mbs::SolveReport r =
        gear_->evaluate(f, &values_[X], &values_[XD], values_[TIRE], values_[TIRE + 1],
                        &values_[DER + N], &values_[DER + 2 * N], &values_[DER + 2 * N + 1]);
    values_[d_iterations] = r.iterations;
    values_[d_residual] = r.residual;
    if (!r.ok) return log.fail(std::string(FMUBIF_NOSE_GEAR_IDENTIFIER) + ": " + r.message);
    for (unsigned i = 0; i < N; ++i) values_[DER + i] = values_[XD + i];
    for (unsigned i = 0; i < std::size(kOutputs); ++i) {
      const Output& o = kOutputs[i];
      values_[kFirstOutput + i] =
          o.measure == kState ? values_[X + o.state] : gear_->measure(o.measure);
    }
    return true;
  }

  // Exact directional derivatives of the derivatives and the continuous outputs w.r.t. the
  // states and the inputs V, Fz: the whole Jacobian from one set of tangent passes per point
  // (cached on the whole value vector, so the importer's one-direction calls at one point cost
  // one set of passes).
  bool directional_derivative(const std::vector<unsigned>& known, const double* seed,
                              const std::vector<unsigned>& unknown, double* out,
                              Log& log) override {
    if (!jac_.valid(values_) && !store_jacobian(log)) return false;
    unsigned missing = 0;
    return jac_.apply(known, seed, unknown, out, missing) ||
           log.fail(std::string(FMUBIF_NOSE_GEAR_IDENTIFIER) +
                    ": no exact directional derivative involving " + spec_.variables[missing].name +
                    " (provided: derivatives and continuous outputs w.r.t. the states and the "
                    "inputs V, Fz)");
  }

  // Physical conditions that involve several variables (single ranges: the variable table).
  bool check_values(Log& log) const override {
    if (!Model::check_values(log)) return false;
    const Structure s = structure_of(values_);
    const Forces f = forces_of(values_);
    bool ok = true;
    char buf[400];
    auto tube = [&](const char* wall, double t, const char* diameter, double D) {
      if (2 * t < D) return;
      std::snprintf(buf, sizeof buf, "NoseGear: %s = %g m must be less than half of %s = %g m",
                    wall, t, diameter, D);
      ok = log.fail(buf);
    };
    tube("cylinder_wall", s.cylinder_wall, "cylinder_diameter", s.cylinder_diameter);
    tube("piston_wall", s.piston_wall, "piston_diameter", s.piston_diameter);
    const double bore = s.cylinder_diameter - 2 * s.cylinder_wall;
    if (s.piston_diameter > bore) {
      std::snprintf(buf, sizeof buf,
                    "NoseGear: piston_diameter = %g m does not fit in the cylinder bore of %g m",
                    s.piston_diameter, bore);
      ok = log.fail(buf);
    }
    // No extension stop is modelled: the gas spring must be compressed beyond its preload.
    const double load = gear::gas_spring_load(s, f), preload = f.gas_p0 * f.gas_area;
    if (load <= preload) {
      std::snprintf(buf, sizeof buf,
                    "NoseGear: Fz = %g N is too small: Fz plus the weight above the gas spring "
                    "(%g N) must exceed the gas preload gas_p0*gas_area = %g N, else the strut "
                    "tops out (no extension stop is modelled)",
                    f.Fz, load - f.Fz, preload);
      ok = log.fail(buf);
    }
    return ok;
  }

  std::vector<double> internal_state() const override {
    if (!gear_) return {};
    const Eigen::VectorXd& q = gear_->system().q();
    return std::vector<double>(q.data(), q.data() + q.size());
  }
  void set_internal_state(const std::vector<double>& s) override {
    if (s.empty() || !gear_ || static_cast<long>(s.size()) != gear_->system().q().size()) {
      gear_.reset();  // rebuilt (from the nominal layout) at the next evaluation
      return;
    }
    gear_->system().q() = Eigen::Map<const Eigen::VectorXd>(s.data(), s.size());
  }

 private:
  // The Jacobian at the current values: the mechanism's rows of the derivatives, then one row per
  // output (its measure's row, or a unit row for a state repeated).
  bool store_jacobian(Log& log) {
    if (!evaluate(log)) return false;  // the solve at these values (warm-started)
    Eigen::MatrixXd G;
    std::string why;
    if (!gear_->jacobian(G, why))
      return log.fail(std::string(FMUBIF_NOSE_GEAR_IDENTIFIER) + ": " + why);
    const unsigned N = n_, X = state_base, M = 2 * N + 2, DER = X + M;
    std::vector<unsigned> knowns, unknowns;
    for (unsigned i = 0; i < M; ++i) knowns.push_back(X + i), unknowns.push_back(DER + i);
    for (unsigned i = 0; i < std::size(kInputs); ++i) knowns.push_back(i);
    Eigen::MatrixXd J(M + std::size(kOutputs), G.cols());
    J.topRows(M) = G.topRows(M);
    for (unsigned i = 0; i < std::size(kOutputs); ++i) {
      const Output& o = kOutputs[i];
      unknowns.push_back(kFirstOutput + i);
      if (o.measure == kState) J.row(M + i) = Eigen::RowVectorXd::Unit(G.cols(), o.state);
      else J.row(M + i) = G.row(M + o.measure);
    }
    jac_.store(values_, std::move(knowns), std::move(unknowns), std::move(J));
    return true;
  }

  // (Re)build the system when a fixed parameter changed; check the partition once per build.
  bool build(Log& log) {
    std::vector<double> fixed(values_.begin() + kFirstFixed, values_.begin() + kFirstOutput);
    if (gear_ && fixed == fixed_) return true;
    try {
      gear_ = std::make_unique<gear::NoseGearSystem>(structure_of(values_));
    } catch (const std::exception& e) {
      gear_.reset();
      return log.fail(std::string("NoseGear: the structure does not fit the meshes: ") + e.what());
    }
    if (static_cast<unsigned>(gear_->n_coords()) != n_) {
      const std::string why =
          "NoseGear: the structure changed the number of independent coordinates from " +
          std::to_string(n_) + " to " + std::to_string(gear_->n_coords()) + " (mesh nodes merged?)";
      gear_.reset();
      return log.fail(why);
    }
    fixed_ = fixed;
    gear_->assemble_guess(values_[state_base + gear::stroke]);
    std::string why;
    if (!gear_->system().check_independent(why)) {
      gear_.reset();
      return log.fail("NoseGear: the independent coordinates do not fit the joints: " + why);
    }
    return true;
  }
  unsigned n_;  // independent coordinates
  std::unique_ptr<gear::NoseGearSystem> gear_;
  std::vector<double> fixed_;
  JacobianCache jac_;
};

}  // namespace

FMUBIF_DEFINE_MODEL(make_spec, NoseGear)

}  // namespace fmubif
