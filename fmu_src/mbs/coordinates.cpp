#include "mbs/coordinates.hpp"

namespace fmubif::mbs {

template <class T>
ScalarExprT<T> GeneralizedCoordinate::value(const KinematicsT<T>& k) const {
  const int b = k.body_of(index_);
  const BodyStateT<T>& s = k(b);
  const int l = index_ - s.offset;
  ScalarExprT<T> e;
  if (l >= 7) {  // a modal coordinate
    e.v = s.eta(l - 7);
    e.vd = s.etad(l - 7);
    e.add(b, Row7T<T>::Zero(), RowXT<T>::Unit(s.eta.size(), l - 7));
    return e;
  }
  e.v = l < 3 ? s.r(l) : s.p(l - 3);
  e.vd = l < 3 ? s.rd(l) : s.pd(l - 3);
  Row7T<T> j = Row7T<T>::Zero();
  j(l) = T(1.0);
  e.add(b, j);
  return e;
}

template <class T>
ScalarExprT<T> AxialCoordinate::value(const KinematicsT<T>& k) const {
  const VecExprT<T> d = body_point(k, bj_, sj_) - body_point(k, bi_, fi_.origin);
  ScalarExprT<T> e = dot(d, body_vector(k, bi_, fi_.z(), fi_.origin));
  e.v += offset_;
  return e;
}

template <class T>
ScalarExprT<T> AngleCoordinate::value(const KinematicsT<T>& k) const {
  const ScalarExprT<T> s = dot(body_vector(k, bi_, si_), body_vector(k, bj_, sj_));
  const ScalarExprT<T> c = dot(body_vector(k, bi_, ci_), body_vector(k, bj_, cj_));
  return atan2(s, c);
}

std::unique_ptr<AngleCoordinate> relative_rotation(std::string name, int bi, const Frame& fi,
                                                   int bj, const Frame& fj) {
  return std::make_unique<AngleCoordinate>(std::move(name), bi, Vec3(-fi.x()), fi.x(), bj, fj.y(),
                                           fj.x());
}

template <class T>
ScalarExprT<T> DistanceCoordinate::value(const KinematicsT<T>& k) const {
  return norm(body_point(k, bj_, sj_) - body_point(k, bi_, si_));
}

#define MBS_INSTANTIATE_VALUE(C)                                                   \
  template ScalarExprT<double> C::value<double>(const KinematicsT<double>&) const; \
  template ScalarExprT<Dual> C::value<Dual>(const KinematicsT<Dual>&) const;
MBS_INSTANTIATE_VALUE(GeneralizedCoordinate)
MBS_INSTANTIATE_VALUE(AxialCoordinate)
MBS_INSTANTIATE_VALUE(AngleCoordinate)
MBS_INSTANTIATE_VALUE(DistanceCoordinate)

}  // namespace fmubif::mbs
