// Force elements. Most act along a natural coordinate c (a distance, a relative angle, a stroke):
// a law gives the resisting generalized force f(c, cdot) and the element adds Q -= f dc/dq,
// which is exact virtual work for springs, dampers, the shimmy damper and the shock absorber.
#pragma once

#include <cmath>
#include <type_traits>
#include <vector>

#include "mbs/coordinates.hpp"
#include "mbs/system.hpp"

namespace fmubif::mbs {

// A force law: the generalized force resisting an increase of the coordinate. Parameters are
// Param (seedable for derivatives with respect to them); a law writes f once as a template and
// declares both scalar types with MBS_LAW_FORCE.
class Law {
 public:
  virtual ~Law() = default;
  virtual double force(double x, double xd) const = 0;
  virtual Dual force(const Dual& x, const Dual& xd) const;  // default: NaN (no tangents)
};
#define MBS_LAW_FORCE                                                           \
  double force(double x, double xd) const override { return f<double>(x, xd); } \
  Dual force(const Dual& x, const Dual& xd) const override { return f<Dual>(x, xd); }

// f = k (x - x0) + c xd.
struct LinearSpringDamper : Law {
  LinearSpringDamper(double k_, double c_, double x0_ = 0.0) : k(k_), c(c_), x0(x0_) {}
  MBS_LAW_FORCE
  template <class T>
  T f(const T& x, const T& xd) const {
    return k.as<T>() * (x - x0.as<T>()) + c.as<T>() * xd;
  }
  Param k, c, x0;
};

// A monotone table f(x) (monotone piecewise-cubic Hermite, Fritsch-Carlson slopes; linear beyond
// the ends) plus linear damping c xd.
class TabulatedSpringDamper : public Law {
 public:
  TabulatedSpringDamper(std::vector<double> x, std::vector<double> f, double c);
  MBS_LAW_FORCE
  template <class T>
  T f(const T& x, const T& xd) const {
    return spring<T>(x) + c.as<T>() * xd;
  }
  double spring(double x) const { return spring<double>(x); }
  template <class T>
  T spring(const T& x) const;
  Param c;

 private:
  std::vector<double> x_, f_, m_;
};

// The shimmy damper: f = scale (c1 w + c2 w |w|_s), |w|_s = sqrt(w^2 + w0^2) - w0 (smooth, so
// that the equations have continuous derivatives of every order at w = 0).
struct ShimmyDamperLaw : Law {
  MBS_LAW_FORCE
  template <class T>
  T f(const T&, const T& w) const {
    using std::sqrt;
    const T w0t = w0.as<T>();
    return scale.as<T>() * (c1.as<T>() * w + c2.as<T>() * w * (sqrt(w * w + w0t * w0t) - w0t));
  }
  Param scale = 1.0, c1 = 0.0, c2 = 0.0, w0 = 1e-2;
};

// Polytropic gas spring of a shock absorber along its stroke s (compression positive):
// f = p0 A (V0 / (V0 - A s))^n - p_atm A + c sdot. Non-finite beyond the gas volume.
struct GasSpringLaw : Law {
  MBS_LAW_FORCE
  template <class T>
  T f(const T& s, const T& sd) const {
    const T A = area.as<T>(), V0t = V0.as<T>(), V = V0t - A * s;
    if (!(value_of(V) > 0.0)) return T(std::nan(""));
    T ratio;
    if constexpr (std::is_same_v<T, double>) ratio = std::pow(V0t / V, n.v);
    else {
      using std::exp;
      using std::log;
      ratio = exp(n.as<T>() * log(V0t / V));
    }
    return p0.as<T>() * A * ratio - p_atm.as<T>() * A + c.as<T>() * sd;
  }
  double spring(double s) const { return force(s, 0.0); }
  Param p0 = 0.0, V0 = 0.0, area = 0.0, n = 1.0, p_atm = 0.0, c = 0.0;
};

// A law acting along a coordinate; remembers the last coordinate value, rate and force, and
// the force's tangents of the last tangent apply (System::solve_tangents).
class CoordinateForce : public ForceElement {
 public:
  CoordinateForce(std::string name, std::unique_ptr<Coordinate> c, std::unique_ptr<Law> law)
      : ForceElement(std::move(name)), coordinate_(std::move(c)), law_(std::move(law)) {}
  MBS_FORCE_APPLY
  Law& law() { return *law_; }
  double value = 0.0, rate = 0.0, force = 0.0;
  Dual force_tangent = Dual(0.0);

 private:
  std::unique_ptr<Coordinate> coordinate_;
  std::unique_ptr<Law> law_;
};

// Translational spring-damper between two body points (along their distance).
std::unique_ptr<CoordinateForce> point_spring_damper(std::string name, int bi, Vec3 si, int bj,
                                                     Vec3 sj, std::unique_ptr<Law> law);
// Rotational spring-damper: the rotation of frame fj relative to fi about their z axis.
std::unique_ptr<CoordinateForce> rotational_spring_damper(std::string name, int bi, const Frame& fi,
                                                          int bj, const Frame& fj,
                                                          std::unique_ptr<Law> law);

// Gravity on every body of a system.
class Gravity : public ForceElement {
 public:
  Gravity(const System& s, Vec3 g) : ForceElement("gravity"), system_(s), g(g) {}
  MBS_FORCE_APPLY

 private:
  const System& system_;

 public:
  Vec3 g;
};

// A force (global components, settable) at a body point.
class AppliedForce : public ForceElement {
 public:
  AppliedForce(std::string name, int b, Vec3 s, Vec3 F)
      : ForceElement(std::move(name)), body(b), point(s), F(F) {}
  MBS_FORCE_APPLY
  int body;
  Vec3 point;
  ParamVec3 F;  // seedable
};

// A moment (global components, settable) on a body.
class AppliedMoment : public ForceElement {
 public:
  AppliedMoment(std::string name, int b, Vec3 n) : ForceElement(std::move(name)), body(b), n(n) {}
  MBS_FORCE_APPLY
  int body;
  ParamVec3 n;  // seedable
};

// A rotor of spin inertia J spinning at the imposed rate Omega relative to its carrier body about
// the body axis a: its extra angular momentum J Omega a turns with the carrier and acts on it as
// the gyroscopic moment -J Omega (omega x a). (Exact for a symmetric rotor at constant Omega.)
class SpinningRotor : public ForceElement {
 public:
  SpinningRotor(std::string name, int b, Vec3 a, double J)
      : ForceElement(std::move(name)), body(b), axis(a), J(J) {}
  MBS_FORCE_APPLY
  int body;
  Vec3 axis;
  double J;
  Param Omega = 0.0;  // seedable (e.g. from a speed)
};

}  // namespace fmubif::mbs
