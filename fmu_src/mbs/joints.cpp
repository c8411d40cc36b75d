#include "mbs/joints.hpp"

#include <cmath>
#include <type_traits>

namespace fmubif::mbs {
namespace {

template <class T>
void spherical_rows(const KinematicsT<T>& k, int bi, const Vec3& si, int bj, const Vec3& sj,
                    ScalarExprT<T>* rows) {
  const VecExprT<T> d = body_point(k, bj, sj) - body_point(k, bi, si);
  for (int c = 0; c < 3; ++c) rows[c] = component(d, c);
}

}  // namespace

template <class T>
void SphericalJoint::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  spherical_rows(k, bi_, si_, bj_, sj_, rows);
}

template <class T>
void RevoluteJoint::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  spherical_rows(k, bi_, fi_.origin, bj_, fj_.origin, rows);
  const VecExprT<T> zj = body_vector(k, bj_, fj_.z(), fj_.origin);
  rows[3] = dot(body_vector(k, bi_, fi_.x(), fi_.origin), zj);
  rows[4] = dot(body_vector(k, bi_, fi_.y(), fi_.origin), zj);
}

template <class T>
void CylindricalJoint::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  const VecExprT<T> d = body_point(k, bj_, fj_.origin) - body_point(k, bi_, fi_.origin);
  const VecExprT<T> xi = body_vector(k, bi_, fi_.x(), fi_.origin),
                    yi = body_vector(k, bi_, fi_.y(), fi_.origin);
  const VecExprT<T> zj = body_vector(k, bj_, fj_.z(), fj_.origin);
  rows[0] = dot(xi, d);
  rows[1] = dot(yi, d);
  rows[2] = dot(xi, zj);
  rows[3] = dot(yi, zj);
}

template <class T>
void TranslationalJoint::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  CylindricalJoint::evaluate(k, rows);
  rows[4] = dot(body_vector(k, bi_, fi_.y(), fi_.origin), body_vector(k, bj_, fj_.x(), fj_.origin));
}

template <class T>
void FixedJoint::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  spherical_rows(k, bi_, fi_.origin, bj_, fj_.origin, rows);
  rows[3] = dot(body_vector(k, bi_, fi_.y(), fi_.origin),
                body_vector(k, bj_, fj_.z(), fj_.origin));  // about x
  rows[4] = dot(body_vector(k, bi_, fi_.z(), fi_.origin),
                body_vector(k, bj_, fj_.x(), fj_.origin));  // about y
  rows[5] = dot(body_vector(k, bi_, fi_.x(), fi_.origin),
                body_vector(k, bj_, fj_.y(), fj_.origin));  // about z
}

template <class T>
void UniversalJoint::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  spherical_rows(k, bi_, si_, bj_, sj_, rows);
  rows[3] = dot(body_vector(k, bi_, ai_, si_), body_vector(k, bj_, aj_, sj_));
}

template <class T>
void PointOnLine::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  const VecExprT<T> d = body_point(k, bi_, si_) - body_point(k, bj_, fj_.origin);
  rows[0] = dot(body_vector(k, bj_, fj_.x(), fj_.origin), d);
  rows[1] = dot(body_vector(k, bj_, fj_.y(), fj_.origin), d);
}

template <class T>
void PointOnCurve::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  const VecExprT<T> d = body_point(k, bi_, si_) - frame_point(k, bj_, fj_.origin);
  const ScalarExprT<T> zeta = dot(body_vector(k, bj_, fj_.z()), d);
  const BodyStateT<T>& sj = k(bj_);
  // The segment of the curve holding zeta (the end segments extrapolate).
  const int nseg = static_cast<int>(nodes_.size()) - 1;
  auto z_of = [&](int i) { return fj_.z().dot(sj.shapes->s[nodes_[i]] - fj_.origin); };
  int seg = 0;
  if (sj.shapes)
    while (seg + 1 < nseg && value_of(zeta.v) >= z_of(seg + 1)) ++seg;
  for (int r = 0; r < 2; ++r) {
    const Vec3 a = fj_.axes.col(r);
    const ScalarExprT<T> offset = dot(body_vector(k, bj_, a), d);
    if (!sj.shapes) {
      rows[r] = offset;
      continue;
    }
    // a . w(zeta) = n(zeta)^T eta with n = sum of Hermite functions times the nodes' shapes.
    const double z0 = z_of(seg), h = z_of(seg + 1) - z0;
    const T t = (zeta.v - z0) / h;
    const T H[4] = {2 * t * t * t - 3 * t * t + 1, t * t * t - 2 * t * t + t,
                    -2 * t * t * t + 3 * t * t, t * t * t - t * t};
    const T dH[4] = {6 * t * t - 6 * t, 3 * t * t - 4 * t + 1, -6 * t * t + 6 * t,
                     3 * t * t - 2 * t};
    const T ddH[4] = {12 * t - 6, 6 * t - 4, -12 * t + 6, 6 * t - 2};
    VecXT<T> n = VecXT<T>::Zero(sj.eta.size()), n1 = n, n2 = n;
    for (int e = 0; e < 2; ++e) {
      const int node = nodes_[seg + e];
      const VecXT<T> g = (sj.shapes->Phi[node].transpose() * a).template cast<T>();  // displacement
      const VecXT<T> q =
          (h * sj.shapes->Psi[node].transpose() * fj_.z().cross(a)).template cast<T>();  // slope
      n += H[2 * e] * g + H[2 * e + 1] * q;
      n1 += (dH[2 * e] * g + dH[2 * e + 1] * q) / T(h);
      n2 += (ddH[2 * e] * g + ddH[2 * e + 1] * q) / T(h * h);
    }
    ScalarExprT<T> w = apply<T>(zeta, n.dot(sj.eta), n1.dot(sj.eta), n2.dot(sj.eta));
    w.vd += n.dot(sj.etad);
    w.h += T(2.0) * zeta.vd * n1.dot(sj.etad);
    w.add(bj_, Row7T<T>::Zero(), RowXT<T>(n.transpose()));
    rows[r] = apply<T>(offset, w, offset.v - w.v, T(1.0), T(-1.0), T(0.0), T(0.0), T(0.0));
  }
}

template <class T>
void Driver::rows(const KinematicsT<T>& k, ScalarExprT<T>* rows) const {
  ScalarExprT<T> e = coordinate_->evaluate(k);
  e.v -= motion.value<T>(k.t);
  if (coordinate_->angular()) {  // modulo 2 pi; the shift is a constant, the tangent passes
    if constexpr (std::is_same_v<T, double>) e.v = std::remainder(e.v, 2.0 * M_PI);
    else
      e.v -=
          2.0 * M_PI * (value_of(e.v) - std::remainder(value_of(e.v), 2.0 * M_PI)) / (2.0 * M_PI);
  }
  e.t1 = -motion.rate<T>(k.t);
  e.t2 = -motion.f2.as<T>();
  rows[0] = e;
}

// The two scalar types every joint is compiled for.
#define MBS_INSTANTIATE_ROWS(J)                                                          \
  template void J::rows<double>(const KinematicsT<double>&, ScalarExprT<double>*) const; \
  template void J::rows<Dual>(const KinematicsT<Dual>&, ScalarExprT<Dual>*) const;
MBS_INSTANTIATE_ROWS(SphericalJoint)
MBS_INSTANTIATE_ROWS(RevoluteJoint)
MBS_INSTANTIATE_ROWS(CylindricalJoint)
MBS_INSTANTIATE_ROWS(TranslationalJoint)
MBS_INSTANTIATE_ROWS(FixedJoint)
MBS_INSTANTIATE_ROWS(UniversalJoint)
MBS_INSTANTIATE_ROWS(PointOnLine)
MBS_INSTANTIATE_ROWS(PointOnCurve)
MBS_INSTANTIATE_ROWS(Driver)

}  // namespace fmubif::mbs
