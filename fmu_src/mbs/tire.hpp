// The tire on a flat runway body (its surface is the runway frame's x-y plane).
// Contact point P: below the wheel centre along the runway normal n. Vertical force from the
// deflection R - h (h the centre's height) and its rate. Side slip from the velocity of P (as a
// point of the wheel body) relative to the runway, in the wheel's heading frame (l = a x n,
// lateral = n x l, a the wheel's spin axis): Vx = v.l, Vy = v.lat.
// Side force and aligning moment are two lagged states (time constant sigma/|Vx|):
//   dFy/dt = (-Cfa Vy - |Vx|_s Fy) / sigma,   dMz/dt = (rp Cfa Vy - |Vx|_s Mz) / sigma,
// i.e. Fy -> Cfa alpha, Mz -> -rp Fy with alpha = -Vy/|Vx|; |Vx|_s = sqrt(Vx^2 + v0^2) keeps V = 0
// regular. Load dependence (Pacejka's Magic Formula, MF-Tyre 6.1 PKY1/PKY2 and PTY1/PTY2): with
// Fz_peak > 0, Cfa and sigma are the peak values, reached at the tire load Fz_peak, and both
// scale with sin(2 atan(Fz/Fz_peak)) (Fz floored at 1 N): linear in Fz at light loads, flat near
// Fz_peak. The same factor on both keeps the lateral tire stiffness Cfa/sigma load-independent.
// Fz_peak = 0: Cfa and sigma are constants. The lagged values are limited smoothly by the
// friction ellipse (pure side slip: |Fy| <= mu Fz): factor 1/sqrt(1 + (Fy/(mu Fz))^2) on both.
// Fy acts at P, Mz about n.
#pragma once

#include "mbs/system.hpp"

namespace fmubif::mbs {

struct TireParameters {
  Param radius = 0.33, kz = 1e6, cz = 0.0, Cfa = 0.0, sigma = 0.3, rp = 0.0, mu = 0.8, v0 = 1e-2,
        Fz_peak = 0.0;
};

// What one apply computes (T: double for values, Dual for their tangents).
template <class T>
struct TireResults {
  T dFy = T(0.0), dMz = T(0.0), Vx = T(0.0), Vy = T(0.0), Fz = T(0.0), Fy = T(0.0), Mz = T(0.0),
    deflection = T(0.0);
  T Cfa = T(0.0), sigma = T(0.0);  // at the current load
};

class Tire : public ForceElement {
 public:
  Tire(std::string name, int wheel, Vec3 spin_axis, int runway, TireParameters p)
      : ForceElement(std::move(name)), par(p), wheel_(wheel), runway_(runway), axis_(spin_axis) {}
  MBS_FORCE_APPLY

  TireParameters par;
  Param Fy_state = 0.0, Mz_state = 0.0;  // the two relaxation states (inputs of apply; seedable)
  // Results of the last apply:
  double dFy = 0.0, dMz = 0.0, Vx = 0.0, Vy = 0.0, Fz = 0.0, Fy = 0.0, Mz = 0.0, deflection = 0.0;
  double Cfa = 0.0, sigma = 0.0;  // at the current load
  TireResults<Dual> tangent;      // of the last tangent apply (System::solve_tangents)

 private:
  int wheel_, runway_;
  Vec3 axis_;
};

}  // namespace fmubif::mbs
