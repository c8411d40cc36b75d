#include "mbs/forces.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace fmubif::mbs {

TabulatedSpringDamper::TabulatedSpringDamper(std::vector<double> x, std::vector<double> f,
                                             double c_)
    : c(c_), x_(std::move(x)), f_(std::move(f)) {
  const std::size_t n = x_.size();
  if (n < 2 || f_.size() != n)
    throw std::invalid_argument("table needs >= 2 points and as many values");
  std::vector<double> d(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    if (!(x_[i + 1] > x_[i])) throw std::invalid_argument("table abscissae must increase");
    d[i] = (f_[i + 1] - f_[i]) / (x_[i + 1] - x_[i]);
    if (d[i] < 0) throw std::invalid_argument("table must be monotone increasing");
  }
  m_.resize(n);
  m_[0] = d[0];
  m_[n - 1] = d[n - 2];
  for (std::size_t i = 1; i + 1 < n; ++i)
    m_[i] = (d[i - 1] * d[i] <= 0) ? 0.0 : 0.5 * (d[i - 1] + d[i]);
  for (std::size_t i = 0; i + 1 < n;
       ++i) {  // Fritsch-Carlson limiter keeps the interpolant monotone
    if (d[i] == 0) {
      m_[i] = m_[i + 1] = 0;
      continue;
    }
    const double a = m_[i] / d[i], b = m_[i + 1] / d[i], s = a * a + b * b;
    if (s > 9) {
      const double t = 3 / std::sqrt(s);
      m_[i] = t * a * d[i];
      m_[i + 1] = t * b * d[i];
    }
  }
}

Dual Law::force(const Dual&, const Dual&) const { return Dual(std::nan("")); }

template <class T>
T TabulatedSpringDamper::spring(const T& x) const {
  const std::size_t n = x_.size();
  const double xv = value_of(x);
  if (xv <= x_[0]) return f_[0] + m_[0] * (x - x_[0]);
  if (xv >= x_[n - 1]) return f_[n - 1] + m_[n - 1] * (x - x_[n - 1]);
  const std::size_t i = std::upper_bound(x_.begin(), x_.end(), xv) - x_.begin() - 1;
  const double h = x_[i + 1] - x_[i];
  const T t = (x - x_[i]) / h;
  const T h00 = (1 + 2 * t) * (1 - t) * (1 - t), h10 = t * (1 - t) * (1 - t);
  const T h01 = t * t * (3 - 2 * t), h11 = t * t * (t - 1);
  return h00 * f_[i] + h10 * h * m_[i] + h01 * f_[i + 1] + h11 * h * m_[i + 1];
}
template double TabulatedSpringDamper::spring<double>(const double&) const;
template Dual TabulatedSpringDamper::spring<Dual>(const Dual&) const;

template <class T>
void CoordinateForce::forces(const KinematicsT<T>& k, GeneralizedForcesT<T>& Q) {
  const ScalarExprT<T> c = coordinate_->evaluate(k);
  const T f = law_->force(c.v, c.vd);
  if constexpr (std::is_same_v<T, double>) {
    value = c.v;
    rate = c.vd;
    force = f;
  } else {
    force_tangent = f;
  }
  Q.add(c, T(-f));
}

std::unique_ptr<CoordinateForce> point_spring_damper(std::string name, int bi, Vec3 si, int bj,
                                                     Vec3 sj, std::unique_ptr<Law> law) {
  auto c = std::make_unique<DistanceCoordinate>(name + ".length", bi, si, bj, sj);
  return std::make_unique<CoordinateForce>(std::move(name), std::move(c), std::move(law));
}

std::unique_ptr<CoordinateForce> rotational_spring_damper(std::string name, int bi, const Frame& fi,
                                                          int bj, const Frame& fj,
                                                          std::unique_ptr<Law> law) {
  auto c = relative_rotation(name + ".angle", bi, fi, bj, fj);
  return std::make_unique<CoordinateForce>(std::move(name), std::move(c), std::move(law));
}

template <class T>
void Gravity::forces(const KinematicsT<T>& k, GeneralizedForcesT<T>& Q) {
  // At the centre of mass, the frame origin; the deformation modes of a flexible body do not move
  // it (they are M-orthogonal to the rigid translations), so this resultant is exact.
  for (int b = 0; b < system_.n_bodies(); ++b)
    Q.add_frame_force(k, b, Vec3T<T>::Zero(),
                      Vec3T<T>((system_.body(b).mass * g).template cast<T>()));
}

template <class T>
void AppliedForce::forces(const KinematicsT<T>& k, GeneralizedForcesT<T>& Q) {
  Q.add_force(k, body, point, F.as<T>());
}

template <class T>
void AppliedMoment::forces(const KinematicsT<T>& k, GeneralizedForcesT<T>& Q) {
  Q.add_moment(k, body, n.as<T>());
}

template <class T>
void SpinningRotor::forces(const KinematicsT<T>& k, GeneralizedForcesT<T>& Q) {
  const BodyStateT<T>& s = k(body);
  const Vec3T<T> a = s.A * axis.template cast<T>();
  Q.add_moment(k, body, Vec3T<T>(-(J * Omega.as<T>()) * s.omega.cross(a)));
}

#define MBS_INSTANTIATE_FORCES(F)                                                           \
  template void F::forces<double>(const KinematicsT<double>&, GeneralizedForcesT<double>&); \
  template void F::forces<Dual>(const KinematicsT<Dual>&, GeneralizedForcesT<Dual>&);
MBS_INSTANTIATE_FORCES(CoordinateForce)
MBS_INSTANTIATE_FORCES(Gravity)
MBS_INSTANTIATE_FORCES(AppliedForce)
MBS_INSTANTIATE_FORCES(AppliedMoment)
MBS_INSTANTIATE_FORCES(SpinningRotor)

}  // namespace fmubif::mbs
