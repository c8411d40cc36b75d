// TrailingWheelDeg: the TrailingWheel equations (docs/trailing_wheel.md) behind another
// interface — other names, another state order, the yaw angle and rate in degrees. A test
// fixture for comparing two FMUs that model the same system (`fmubif compare`).
#include <cmath>

#include "fmi2/model.hpp"
#include "models/trailing_wheel/trailing_wheel.hpp"

namespace fmubif {
namespace {

enum Vr : unsigned {
  side_force,
  yaw_deg,
  yaw_rate_deg,
  der_side_force,
  der_yaw_deg,
  der_yaw_rate_deg,
  speed,
  stiffness,
  damping,
  cubic_damping,
  trail,
  cornering_stiffness,
  relaxation_length,
  inertia,
  kingpin_moment,
  count
};

ModelSpec make_spec() {
  ModelSpec s;
  s.model_name = "TrailingWheelDeg";
  s.model_identifier = "TrailingWheelDeg";
  s.description =
      "TrailingWheel with renamed variables, reordered states and angles in degrees (test fixture)";
  s.provides_directional_derivative = true;
  s.stop_time = 5.0;
  std::vector<Variable>& v = s.variables;
  v.resize(count);
  v[side_force] = state("tire.side_force", 0.0, "N", "lagged tire side force", 1000.0);
  v[yaw_deg] = state("wheel.yaw", 0.05 * 180.0 / M_PI, "deg", "yaw angle about the king pin", 5.0);
  v[yaw_rate_deg] = state("wheel.yaw_rate", 0.0, "deg/s", "yaw rate", 50.0);
  v[der_side_force] = derivative("der(tire.side_force)", side_force, "N/s");
  v[der_yaw_deg] = derivative("der(wheel.yaw)", yaw_deg, "deg/s");
  v[der_yaw_rate_deg] = derivative("der(wheel.yaw_rate)", yaw_rate_deg, "deg/s2");
  v[speed] = parameter("speed", 3.0, "m/s", "forward speed", Variability::tunable, 0.0);
  v[stiffness] = parameter("kingpin.stiffness", 2000.0, "N.m/rad", "torsional stiffness",
                           Variability::tunable, 0.0);
  v[damping] =
      parameter("kingpin.damping", 7.0, "N.m.s/rad", "linear damping", Variability::tunable, 0.0);
  v[cubic_damping] = parameter("kingpin.cubic_damping", 0.0, "N.m.s3/rad3", "cubic damping");
  v[trail] = parameter("geometry.trail", 0.1, "m", "mechanical trail");
  v[cornering_stiffness] = parameter("tire.cornering_stiffness", 2.0e4, "N/rad",
                                     "cornering stiffness", Variability::tunable, 0.0);
  v[relaxation_length] = parameter("tire.relaxation_length", 0.3, "m", "relaxation length",
                                   Variability::tunable, 1e-6);
  v[inertia] = parameter("wheel.inertia", 1.0, "kg.m2", "yaw inertia", Variability::tunable, 1e-9);
  v[kingpin_moment] =
      output("kingpin.moment", "N.m", "moment of the tire side force about the king pin");
  return s;
}

struct Equations {
  template <class T>
  static bool eval(std::vector<T>& x, Log&) {
    const double deg = M_PI / 180.0;
    const T psi = x[yaw_deg] * deg;
    const T w = x[yaw_rate_deg] * deg;
    const T& fy = x[side_force];
    x[der_yaw_deg] = x[yaw_rate_deg];
    const T psi_ddot = trailing_wheel::yaw_acceleration(psi, w, fy, x[stiffness], x[damping],
                                                        x[cubic_damping], x[trail], x[inertia]);
    x[der_yaw_rate_deg] = psi_ddot / deg;
    x[der_side_force] = trailing_wheel::side_force_rate(
        psi, w, fy, x[speed], x[trail], x[cornering_stiffness], x[relaxation_length]);
    x[kingpin_moment] = trailing_wheel::kingpin_moment(fy, x[trail]);
    return true;
  }
};

}  // namespace

FMUBIF_DEFINE_MODEL(make_spec, EquationModel<Equations>)

}  // namespace fmubif
