// The castor wheel's equations (docs/trailing_wheel.md), in SI units and radians: the one copy
// behind both TrailingWheel.fmu and TrailingWheelDeg.fmu, whatever their interfaces. T is double
// or a dual number (EquationModel).
#pragma once

#include <cmath>

namespace fmubif::trailing_wheel {

// psi'' = (-k psi - c psi' - c3 psi'^3 - e Fy) / Iz
template <class T>
T yaw_acceleration(const T& psi, const T& w, const T& Fy, const T& k, const T& c, const T& c3,
                   const T& e, const T& Iz) {
  return (-k * psi - c * w - c3 * w * w * w - e * Fy) / Iz;
}

// Fy' = (Cfa (V sin psi + e psi') - V cos psi Fy) / sigma
template <class T>
T side_force_rate(const T& psi, const T& w, const T& Fy, const T& V, const T& e, const T& Cfa,
                  const T& sigma) {
  using std::cos;
  using std::sin;
  return (Cfa * (V * sin(psi) + e * w) - V * cos(psi) * Fy) / sigma;
}

// The moment of the side force about the king pin.
template <class T>
T kingpin_moment(const T& Fy, const T& e) {
  return -e * Fy;
}

}  // namespace fmubif::trailing_wheel
