#include "mbs/tire.hpp"

#include <algorithm>
#include <cmath>
#include <type_traits>

namespace fmubif::mbs {
namespace {

double arctan(double x) { return std::atan(x); }
Dual arctan(const Dual& x) {
  return Dual(std::atan(x.value()), x.derivatives() / (1.0 + x.value() * x.value()));
}

}  // namespace

template <class T>
void Tire::forces(const KinematicsT<T>& k, GeneralizedForcesT<T>& Q) {
  using std::sin;
  using std::sqrt;
  const BodyStateT<T>& w = k(wheel_);
  const BodyStateT<T>& g = k(runway_);
  const Vec3T<T> n = g.A.col(2);
  const Vec3T<T> a = w.A * axis_.template cast<T>();
  const Vec3T<T> l = a.cross(n).normalized();
  const Vec3T<T> lat = n.cross(l);
  const T h = (w.r - g.r).dot(n);
  const Vec3T<T> P = w.r - h * n;
  const Vec3T<T> v = w.rd + w.omega.cross(P - w.r) - g.rd;  // the runway translates only
  TireResults<T> o;
  o.Vx = v.dot(l);
  o.Vy = v.dot(lat);
  o.deflection = par.radius.as<T>() - h;
  const T hd = (w.rd - g.rd).dot(n);
  o.Fz = par.kz.as<T>() * o.deflection - par.cz.as<T>() * hd;
  const T load = value_of(o.Fz) > 1.0 ? o.Fz : T(1.0);
  const T scale =
      par.Fz_peak.v > 0.0 ? T(sin(2.0 * arctan(T(load / par.Fz_peak.as<T>())))) : T(1.0);
  o.Cfa = scale * par.Cfa.as<T>();
  o.sigma = scale * par.sigma.as<T>();
  const T v0 = par.v0.as<T>(), Fys = Fy_state.as<T>(), Mzs = Mz_state.as<T>();
  const T speed = sqrt(o.Vx * o.Vx + v0 * v0);
  o.dFy = (-o.Cfa * o.Vy - speed * Fys) / o.sigma;
  o.dMz = (par.rp.as<T>() * o.Cfa * o.Vy - speed * Mzs) / o.sigma;
  const T Fmax = par.mu.as<T>() * load;
  const T limit = 1.0 / sqrt(1.0 + (Fys / Fmax) * (Fys / Fmax));
  o.Fy = limit * Fys;
  o.Mz = limit * Mzs;
  Q.add_force_at(k, wheel_, Vec3T<T>(w.A.transpose() * (P - w.r)), Vec3T<T>(o.Fz * n + o.Fy * lat));
  Q.add_moment(k, wheel_, Vec3T<T>(o.Mz * n));
  if constexpr (std::is_same_v<T, double>) {
    dFy = o.dFy, dMz = o.dMz, Vx = o.Vx, Vy = o.Vy, Fz = o.Fz, Fy = o.Fy, Mz = o.Mz,
    deflection = o.deflection;
    Cfa = o.Cfa, sigma = o.sigma;
  } else {
    tangent = o;
  }
}
template void Tire::forces<double>(const KinematicsT<double>&, GeneralizedForcesT<double>&);
template void Tire::forces<Dual>(const KinematicsT<Dual>&, GeneralizedForcesT<Dual>&);

}  // namespace fmubif::mbs
