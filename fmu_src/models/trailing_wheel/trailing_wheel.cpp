// TrailingWheel: the classic castor-wheel shimmy model of tire mechanics, the closed-form
// fixture of fmubif. Derivation of its characteristic polynomial and critical speeds:
// docs/trailing_wheel.md.
//
// A wheel swivels about a vertical king pin that moves forward at speed V; the contact point
// trails the king pin by e. States: yaw angle psi, yaw rate psi_dot, and the tire side force Fy,
// which lags the steady-state force by first-order relaxation (relaxation length sigma).
//   Iz psi'' = -k psi - c psi' - c3 psi'^3 - e Fy
//   sigma Fy' = Cfa (V sin psi + e psi') - V cos psi Fy
// V sin psi + e psi' is minus the lateral velocity of the contact point in the wheel frame and
// V cos psi its longitudinal velocity; dividing by V is avoided so that V = 0 stays regular.
// The equations themselves: trailing_wheel.hpp.
#include "models/trailing_wheel/trailing_wheel.hpp"
#include "fmi2/model.hpp"

namespace fmubif {
namespace {

enum Vr : unsigned {
  psi,
  psi_dot,
  Fy,
  der_psi,
  der_psi_dot,
  der_Fy,
  V,
  k,
  c,
  c3,
  e,
  Cfa,
  sigma,
  Iz,
  Mz,
  count
};

ModelSpec make_spec() {
  ModelSpec s;
  s.model_name = "TrailingWheel";
  s.model_identifier = "TrailingWheel";
  s.description =
      "Castor wheel with trail, king-pin stiffness and damping, and a relaxed tire side force";
  s.provides_directional_derivative = true;
  s.stop_time = 5.0;
  std::vector<Variable>& v = s.variables;
  v.resize(count);
  v[psi] = state("psi", 0.05, "rad", "yaw angle of the wheel about the king pin", 0.1);
  v[psi_dot] = state("psi_dot", 0.0, "rad/s", "yaw rate", 1.0);
  v[Fy] = state("Fy", 0.0, "N", "lagged tire side force, perpendicular to the wheel plane", 1000.0);
  v[der_psi] = derivative("der(psi)", psi, "rad/s");
  v[der_psi_dot] = derivative("der(psi_dot)", psi_dot, "rad/s2");
  v[der_Fy] = derivative("der(Fy)", Fy, "N/s");
  v[V] = parameter("V", 3.0, "m/s", "forward speed of the king pin", Variability::tunable, 0.0);
  v[k] = parameter("k", 2000.0, "N.m/rad", "torsional stiffness about the king pin",
                   Variability::tunable, 0.0);
  v[c] = parameter("c", 7.0, "N.m.s/rad", "linear damping about the king pin", Variability::tunable,
                   0.0);
  v[c3] =
      parameter("c3", 0.0, "N.m.s3/rad3", "cubic damping coefficient (sets the Hopf criticality)");
  v[e] = parameter("e", 0.1, "m", "mechanical trail (king pin ahead of the contact point)");
  v[Cfa] = parameter("Cfa", 2.0e4, "N/rad", "cornering stiffness", Variability::tunable, 0.0);
  v[sigma] = parameter("sigma", 0.3, "m", "relaxation length", Variability::tunable, 1e-6);
  v[Iz] =
      parameter("Iz", 1.0, "kg.m2", "yaw inertia about the king pin", Variability::tunable, 1e-9);
  v[Mz] = output("Mz", "N.m", "moment of the tire side force about the king pin");
  return s;
}

struct Equations {
  template <class T>
  static bool eval(std::vector<T>& x, Log&) {
    x[der_psi] = x[psi_dot];
    x[der_psi_dot] =
        trailing_wheel::yaw_acceleration(x[psi], x[psi_dot], x[Fy], x[k], x[c], x[c3], x[e], x[Iz]);
    x[der_Fy] =
        trailing_wheel::side_force_rate(x[psi], x[psi_dot], x[Fy], x[V], x[e], x[Cfa], x[sigma]);
    x[Mz] = trailing_wheel::kingpin_moment(x[Fy], x[e]);
    return true;
  }
};

}  // namespace

FMUBIF_DEFINE_MODEL(make_spec, EquationModel<Equations>)

}  // namespace fmubif
