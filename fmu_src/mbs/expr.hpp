// Kinematic expressions of the augmented (Cartesian + Euler parameter) formulation.
//
// Every constraint, natural coordinate and force law is built from a few primitives (a point
// or a vector fixed in a body, dot products, atan2, sqrt). Each expression carries, at the
// current (q, qdot):
//   v   its value,
//   vd  its time derivative  (Jacobian times qdot),
//   h   the quadratic velocity term (d(Jacobian*qdot)/dq * qdot), so that
//       d2v/dt2 = Jacobian * qddot + h,   gamma = -h  (Haug's acceleration right-hand side),
//   and its Jacobian, stored per body as 7 columns (r, p) over at most a few bodies, plus, for a
//   flexible body, n_eta columns for its modal coordinates (empty for a rigid body).
// Composing expressions by the chain rule keeps every Jacobian and gamma analytic.
//
// A flexible body (floating frame of reference) has q = [r, p, eta]. Its material points and
// vectors move with the nearest node of its mesh: a point s at offset d from node n sits at
// r + A (s + (Phi_n - [d x] Psi_n) eta) (rigidly attached to the node, exact at it), a vector a
// at that location is A (a + (Psi_n eta) x a) (the node's small elastic rotation). Put joint and
// force attachment points at nodes. Without a location, body_vector is the floating frame's.
//
// Scalar type: every expression is a template over T, instantiated with double (the derivative
// request) and with Dual (forward-mode tangents in kLanes directions at once, for exact
// directional derivatives; see System::solve_tangents). Geometry given by the model (body
// points, axes, mode shapes) stays double; what depends on q, qdot, t or a seeded parameter is T.
#pragma once

#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <unsupported/Eigen/AutoDiff>

namespace fmubif::mbs {

// Tangent lanes carried by a Dual: one derivative pass yields up to kLanes directions.
constexpr int kLanes = 16;
using Lanes = Eigen::Matrix<double, kLanes, 1>;
using Dual = Eigen::AutoDiffScalar<Lanes>;

template <class T>
using Vec3T = Eigen::Matrix<T, 3, 1>;
template <class T>
using Vec4T = Eigen::Matrix<T, 4, 1>;
template <class T>
using Mat3T = Eigen::Matrix<T, 3, 3>;
template <class T>
using Mat34T = Eigen::Matrix<T, 3, 4>;
template <class T>
using Mat37T = Eigen::Matrix<T, 3, 7>;
template <class T>
using Row7T = Eigen::Matrix<T, 1, 7>;
template <class T>
using RowXT = Eigen::Matrix<T, 1, Eigen::Dynamic>;
template <class T>
using VecXT = Eigen::Matrix<T, Eigen::Dynamic, 1>;
template <class T>
using MatXT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;

using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Mat3 = Eigen::Matrix3d;
using Mat34 = Eigen::Matrix<double, 3, 4>;
using Mat37 = Eigen::Matrix<double, 3, 7>;
using Row7 = Eigen::Matrix<double, 1, 7>;

// The value of a scalar of either kind (for branches, table look-ups, messages).
inline double value_of(double x) { return x; }
inline double value_of(const Dual& x) { return x.value(); }
// A constant (zero tangent) of type T.
template <class T>
inline T constant(double x) {
  return T(x);
}

// A model parameter that a model may seed for derivatives: a value (what the double path
// reads, through the implicit conversion) and its tangent lanes (zero unless seeded).
// Assigning a double sets the value and clears the seeds.
struct Param {
  double v = 0.0;
  Lanes d = Lanes::Zero();
  Param(double x = 0.0) : v(x) {}  // NOLINT: a parameter is set from a number
  Param& operator=(double x) {
    v = x;
    d.setZero();
    return *this;
  }
  operator double() const { return v; }
  template <class T>
  T as() const;
};
template <>
inline double Param::as<double>() const {
  return v;
}
template <>
inline Dual Param::as<Dual>() const {
  return Dual(v, d);
}

// A seedable vector parameter (a force, a moment): value and 3 x kLanes tangents.
struct ParamVec3 {
  Vec3 v = Vec3::Zero();
  Eigen::Matrix<double, 3, kLanes> d = Eigen::Matrix<double, 3, kLanes>::Zero();
  ParamVec3() = default;
  ParamVec3(const Vec3& x) : v(x) {}  // NOLINT
  ParamVec3& operator=(const Vec3& x) {
    v = x;
    d.setZero();
    return *this;
  }
  operator const Vec3&() const { return v; }
  template <class T>
  Vec3T<T> as() const;
};
template <>
inline Vec3 ParamVec3::as<double>() const {
  return v;
}
template <>
inline Vec3T<Dual> ParamVec3::as<Dual>() const {
  Vec3T<Dual> r;
  for (int i = 0; i < 3; ++i) r(i) = Dual(v(i), d.row(i).transpose());
  return r;
}

constexpr int ground = -1;  // body id of the fixed frame: it has no coordinates

// Adds b to a, where an empty matrix stands for "no modal columns".
template <class M>
void accumulate(M& a, const M& b) {
  if (b.size() == 0) return;
  if (a.size() == 0) a = b;
  else a += b;
}

template <class T>
inline Mat3T<T> skew(const Vec3T<T>& a) {
  Mat3T<T> s;
  s << T(0), -a.z(), a.y(), a.z(), T(0), -a.x(), -a.y(), a.x(), T(0);
  return s;
}
inline Mat3 skew(const Vec3& a) { return skew<double>(a); }

// Haug's E and G matrices of the Euler parameters p = (e0, e1, e2, e3): A = E G^T,
// omega (global) = 2 E pdot, omega' (body) = 2 G pdot.
template <class T>
inline Mat34T<T> E_of(const Vec4T<T>& p) {
  Mat34T<T> m;
  m.col(0) = -p.template tail<3>();
  m.template rightCols<3>() = skew<T>(p.template tail<3>()) + p(0) * Mat3T<T>::Identity();
  return m;
}
template <class T>
inline Mat34T<T> G_of(const Vec4T<T>& p) {
  Mat34T<T> m;
  m.col(0) = -p.template tail<3>();
  m.template rightCols<3>() = -skew<T>(p.template tail<3>()) + p(0) * Mat3T<T>::Identity();
  return m;
}
inline Mat34 E_of(const Vec4& p) { return E_of<double>(p); }
inline Mat34 G_of(const Vec4& p) { return G_of<double>(p); }
// The rotation matrix as the quadratic form E G^T (a rotation when |p| = 1; the exact
// derivatives below are those of this form, so they hold off the unit sphere too).
template <class T>
inline Mat3T<T> A_of(const Vec4T<T>& p) {
  return E_of<T>(p) * G_of<T>(p).transpose();
}
inline Mat3 A_of(const Vec4& p) { return A_of<double>(p); }
// B(p, a) = d(A(p) a)/dp. It is linear in p, hence
// d/dt (B(p,a) pdot) = B(pdot,a) pdot + B(p,a) pddot.
template <class T>
inline Mat34T<T> B_of(const Vec4T<T>& p, const Vec3T<T>& a) {
  const Mat3T<T> m = p(0) * Mat3T<T>::Identity() + skew<T>(p.template tail<3>());
  Mat34T<T> b;
  b.col(0) = T(2.0) * (m * a);
  b.template rightCols<3>() = T(2.0) * (p.template tail<3>() * a.transpose() - m * skew<T>(a));
  return b;
}
inline Mat34 B_of(const Vec4& p, const Vec3& a) { return B_of<double>(p, a); }
inline Vec4 euler_parameters(const Eigen::Quaterniond& q) {
  return Vec4(q.w(), q.x(), q.y(), q.z());
}
inline Vec4 euler_parameters(const Mat3& rotation) {
  return euler_parameters(Eigen::Quaterniond(rotation).normalized());
}

// The mode shapes of a flexible body at its mesh nodes, in body axes (origin at the undeformed
// centre of mass).
struct NodalShapes {
  std::vector<Vec3> s;               // undeformed node positions
  std::vector<Eigen::MatrixXd> Phi;  // 3 x n_eta each: node translation per modal coordinate
  std::vector<Eigen::MatrixXd> Psi;  // 3 x n_eta each: node small rotation per modal coordinate
  int n_modes() const { return Phi.empty() ? 0 : static_cast<int>(Phi[0].cols()); }
  int nearest(const Vec3& x) const {
    int best = 0;
    for (int n = 1; n < static_cast<int>(s.size()); ++n)
      if ((s[n] - x).squaredNorm() < (s[best] - x).squaredNorm()) best = n;
    return best;
  }
};

// Position and velocity of one body, as read from q and qdot.
template <class T>
struct BodyStateT {
  Vec3T<T> r = Vec3T<T>::Zero(), rd = Vec3T<T>::Zero();
  Vec4T<T> p = Vec4T<T>(T(1), T(0), T(0), T(0)), pd = Vec4T<T>::Zero();
  Mat3T<T> A = Mat3T<T>::Identity();
  Vec3T<T> omega = Vec3T<T>::Zero();    // angular velocity, global components
  int offset = 0;                       // index of r.x in q
  const NodalShapes* shapes = nullptr;  // a flexible body's; null for a rigid body
  VecXT<T> eta, etad;                   // modal coordinates and rates (empty for a rigid body)
  int width() const { return 7 + static_cast<int>(eta.size()); }
};
using BodyState = BodyStateT<double>;

// The bodies' states at one (q, qdot, t); ground is body -1.
template <class T>
class KinematicsT {
 public:
  double t = 0.0;
  std::vector<BodyStateT<T>> bodies;
  const BodyStateT<T>& operator()(int b) const { return b == ground ? ground_ : bodies[b]; }
  // The body whose coordinates include q[index] (-1 if none).
  int body_of(int index) const {
    for (int b = 0; b < static_cast<int>(bodies.size()); ++b)
      if (index >= bodies[b].offset && index < bodies[b].offset + bodies[b].width()) return b;
    return ground;
  }

 private:
  BodyStateT<T> ground_;
};
using Kinematics = KinematicsT<double>;

// A vector-valued expression (3 components) with its Jacobian over up to two bodies.
template <class T>
struct VecExprT {
  Vec3T<T> v = Vec3T<T>::Zero(), vd = Vec3T<T>::Zero(), h = Vec3T<T>::Zero();
  int n = 0;
  std::array<int, 2> body{ground, ground};
  std::array<Mat37T<T>, 2> J;
  std::array<MatXT<T>, 2> Je;  // 3 x n_eta modal columns of a flexible body

  // Copies only the n bodies in use (a Dual expression is mostly its Jacobian: copying the
  // unused blocks dominated the tangent pass).
  VecExprT() = default;
  VecExprT(const VecExprT& o) { *this = o; }
  VecExprT& operator=(const VecExprT& o) {
    v = o.v, vd = o.vd, h = o.h, n = o.n, body = o.body;
    for (int k = 0; k < n; ++k) J[k] = o.J[k], Je[k] = o.Je[k];
    for (int k = n; k < 2; ++k)
      if (Je[k].size()) Je[k].resize(0, 0);
    return *this;
  }

  void add(int b, const Mat37T<T>& j) {
    if (b == ground) return;
    for (int k = 0; k < n; ++k)
      if (body[k] == b) {
        J[k] += j;
        return;
      }
    body[n] = b;
    J[n++] = j;
  }
  void add(int b, const Mat37T<T>& j, const MatXT<T>& je) {
    if (b == ground) return;
    for (int k = 0; k < n; ++k)
      if (body[k] == b) {
        J[k] += j;
        accumulate(Je[k], je);
        return;
      }
    body[n] = b;
    Je[n] = je;
    J[n++] = j;
  }
};
using VecExpr = VecExprT<double>;

// A scalar expression with its Jacobian over up to four bodies, and (for drivers) its
// explicit time derivatives t1 = d/dt, t2 = d2/dt2 at fixed q.
template <class T>
struct ScalarExprT {
  T v = T(0.0), vd = T(0.0), h = T(0.0), t1 = T(0.0), t2 = T(0.0);
  int n = 0;
  std::array<int, 4> body{ground, ground, ground, ground};
  std::array<Row7T<T>, 4> J;
  std::array<RowXT<T>, 4> Je;  // n_eta modal columns of a flexible body

  ScalarExprT() = default;  // copies: only the n bodies in use, as VecExprT
  ScalarExprT(const ScalarExprT& o) { *this = o; }
  ScalarExprT& operator=(const ScalarExprT& o) {
    v = o.v, vd = o.vd, h = o.h, t1 = o.t1, t2 = o.t2, n = o.n, body = o.body;
    for (int k = 0; k < n; ++k) J[k] = o.J[k], Je[k] = o.Je[k];
    for (int k = n; k < 4; ++k)
      if (Je[k].size()) Je[k].resize(0);
    return *this;
  }

  void add(int b, const Row7T<T>& j) {
    if (b == ground) return;
    for (int k = 0; k < n; ++k)
      if (body[k] == b) {
        J[k] += j;
        return;
      }
    body[n] = b;
    J[n++] = j;
  }
  void add(int b, const Row7T<T>& j, const RowXT<T>& je) {
    if (b == ground) return;
    for (int k = 0; k < n; ++k)
      if (body[k] == b) {
        J[k] += j;
        accumulate(Je[k], je);
        return;
      }
    body[n] = b;
    Je[n] = je;
    J[n++] = j;
  }
  // d2v/dt2 for given qddot of the bodies involved is sum J qddot + h; gamma = -h - t2.
  T gamma() const { return -h - t2; }
};
using ScalarExpr = ScalarExprT<double>;

// A body vector or point c = c0 + C eta of a flexible body (body components; C is 3 x n_eta),
// plus r for a point.
template <class T>
inline VecExprT<T> flexible_vector(const BodyStateT<T>& st, int b, const Vec3& c0,
                                   const Eigen::MatrixXd& C, bool point) {
  const auto Ct = C.template cast<T>();
  const Vec3T<T> c = c0.template cast<T>() + Ct * st.eta, cd = Ct * st.etad;
  const Mat34T<T> B = B_of<T>(st.p, c);
  VecExprT<T> e;
  e.v = st.A * c;
  e.vd = B * st.pd + st.A * cd;
  e.h = B_of<T>(st.pd, c) * st.pd +
        T(2.0) * (B_of<T>(st.p, cd) * st.pd);  // d/dt A = B(p, .) pd, twice
  Mat37T<T> j;
  j.template leftCols<3>().setZero();
  if (point) {
    e.v += st.r;
    e.vd += st.rd;
    j.template leftCols<3>().setIdentity();
  }
  j.template rightCols<4>() = B;
  e.add(b, j, MatXT<T>(st.A * Ct));
  return e;
}

// A vector fixed in body b (body components a); for a flexible body, in its floating frame.
template <class T>
inline VecExprT<T> body_vector(const KinematicsT<T>& k, int b, const Vec3& a) {
  const BodyStateT<T>& s = k(b);
  const Vec3T<T> at = a.template cast<T>();
  VecExprT<T> e;
  e.v = s.A * at;
  if (b == ground) return e;
  const Mat34T<T> B = B_of<T>(s.p, at);
  e.vd = B * s.pd;
  e.h = B_of<T>(s.pd, at) * s.pd;
  Mat37T<T> j;
  j.template leftCols<3>().setZero();
  j.template rightCols<4>() = B;
  e.add(b, j);
  return e;
}

// A vector a of body b at the body point `at` (for a flexible body it turns with the nearest
// node's elastic rotation; for a rigid body `at` does not matter).
template <class T>
inline VecExprT<T> body_vector(const KinematicsT<T>& k, int b, const Vec3& a, const Vec3& at) {
  const BodyStateT<T>& st = k(b);
  if (!st.shapes) return body_vector(k, b, a);
  return flexible_vector(st, b, a, -skew(a) * st.shapes->Psi[st.shapes->nearest(at)], false);
}

// The global position of a point fixed in body b's frame (body components s); for a flexible
// body, a point of its floating frame.
template <class T>
inline VecExprT<T> frame_point(const KinematicsT<T>& k, int b, const Vec3& s) {
  const BodyStateT<T>& st = k(b);
  const Vec3T<T> sT = s.template cast<T>();
  VecExprT<T> e;
  e.v = st.r + st.A * sT;
  if (b == ground) return e;
  const Mat34T<T> B = B_of<T>(st.p, sT);
  e.vd = st.rd + B * st.pd;
  e.h = B_of<T>(st.pd, sT) * st.pd;
  Mat37T<T> j;
  j.template leftCols<3>().setIdentity();
  j.template rightCols<4>() = B;
  e.add(b, j);
  return e;
}

// The global position of a point of body b (body components s); for a flexible body it moves
// with the nearest node.
template <class T>
inline VecExprT<T> body_point(const KinematicsT<T>& k, int b, const Vec3& s) {
  const BodyStateT<T>& st = k(b);
  if (!st.shapes) return frame_point(k, b, s);
  const int n = st.shapes->nearest(s);
  const Vec3 d = s - st.shapes->s[n];
  return flexible_vector(st, b, s, st.shapes->Phi[n] - skew(d) * st.shapes->Psi[n], true);
}

template <class T>
inline VecExprT<T> operator-(const VecExprT<T>& a, const VecExprT<T>& b) {
  VecExprT<T> e;
  e.v = a.v - b.v;
  e.vd = a.vd - b.vd;
  e.h = a.h - b.h;
  for (int k = 0; k < a.n; ++k) {
    if (a.Je[k].size()) e.add(a.body[k], a.J[k], a.Je[k]);
    else e.add(a.body[k], a.J[k]);
  }
  for (int k = 0; k < b.n; ++k) {
    if (b.Je[k].size()) e.add(b.body[k], Mat37T<T>(-b.J[k]), MatXT<T>(-b.Je[k]));
    else e.add(b.body[k], Mat37T<T>(-b.J[k]));
  }
  return e;
}

template <class T>
inline ScalarExprT<T> dot(const VecExprT<T>& a, const VecExprT<T>& b) {
  ScalarExprT<T> e;
  e.v = a.v.dot(b.v);
  e.vd = a.vd.dot(b.v) + a.v.dot(b.vd);
  e.h = a.h.dot(b.v) + a.v.dot(b.h) + T(2.0) * a.vd.dot(b.vd);
  for (int k = 0; k < a.n; ++k) {
    if (a.Je[k].size())
      e.add(a.body[k], Row7T<T>(b.v.transpose() * a.J[k]), RowXT<T>(b.v.transpose() * a.Je[k]));
    else e.add(a.body[k], Row7T<T>(b.v.transpose() * a.J[k]));
  }
  for (int k = 0; k < b.n; ++k) {
    if (b.Je[k].size())
      e.add(b.body[k], Row7T<T>(a.v.transpose() * b.J[k]), RowXT<T>(a.v.transpose() * b.Je[k]));
    else e.add(b.body[k], Row7T<T>(a.v.transpose() * b.J[k]));
  }
  return e;
}

// Component i of a vector expression (global axes).
template <class T>
inline ScalarExprT<T> component(const VecExprT<T>& a, int i) {
  ScalarExprT<T> e;
  e.v = a.v(i);
  e.vd = a.vd(i);
  e.h = a.h(i);
  for (int k = 0; k < a.n; ++k) {
    if (a.Je[k].size()) e.add(a.body[k], Row7T<T>(a.J[k].row(i)), RowXT<T>(a.Je[k].row(i)));
    else e.add(a.body[k], Row7T<T>(a.J[k].row(i)));
  }
  return e;
}

// f(a) by the chain rule, given f', f''.
template <class T>
inline ScalarExprT<T> apply(const ScalarExprT<T>& a, const T& f, const T& f1, const T& f2) {
  ScalarExprT<T> e;
  e.v = f;
  e.vd = f1 * a.vd;
  e.h = f1 * a.h + f2 * a.vd * a.vd;
  e.t1 = f1 * a.t1;
  e.t2 = f1 * a.t2 + f2 * a.t1 * a.t1;
  for (int k = 0; k < a.n; ++k) {
    if (a.Je[k].size()) e.add(a.body[k], Row7T<T>(f1 * a.J[k]), RowXT<T>(f1 * a.Je[k]));
    else e.add(a.body[k], Row7T<T>(f1 * a.J[k]));
  }
  return e;
}

// f(a, b) by the chain rule, given the first and second partial derivatives.
template <class T>
inline ScalarExprT<T> apply(const ScalarExprT<T>& a, const ScalarExprT<T>& b, const T& f,
                            const T& fa, const T& fb, const T& faa, const T& fab, const T& fbb) {
  ScalarExprT<T> e;
  e.v = f;
  e.vd = fa * a.vd + fb * b.vd;
  e.h = fa * a.h + fb * b.h + faa * a.vd * a.vd + T(2.0) * fab * a.vd * b.vd + fbb * b.vd * b.vd;
  for (int k = 0; k < a.n; ++k) {
    if (a.Je[k].size()) e.add(a.body[k], Row7T<T>(fa * a.J[k]), RowXT<T>(fa * a.Je[k]));
    else e.add(a.body[k], Row7T<T>(fa * a.J[k]));
  }
  for (int k = 0; k < b.n; ++k) {
    if (b.Je[k].size()) e.add(b.body[k], Row7T<T>(fb * b.J[k]), RowXT<T>(fb * b.Je[k]));
    else e.add(b.body[k], Row7T<T>(fb * b.J[k]));
  }
  return e;
}

template <class T>
inline ScalarExprT<T> scaled(const ScalarExprT<T>& a, double c) {
  return apply<T>(a, T(c) * a.v, T(c), T(0.0));
}

// atan2(s, c): an angle from its sine- and cosine-like measures.
template <class T>
inline ScalarExprT<T> atan2(const ScalarExprT<T>& s, const ScalarExprT<T>& c) {
  using std::atan2;
  const T r2 = s.v * s.v + c.v * c.v, r4 = r2 * r2;
  return apply<T>(s, c, T(atan2(s.v, c.v)), T(c.v / r2), T(-s.v / r2), T(-2.0 * s.v * c.v / r4),
                  T((s.v * s.v - c.v * c.v) / r4), T(2.0 * s.v * c.v / r4));
}

// |a| of a vector expression (a length).
template <class T>
inline ScalarExprT<T> norm(const VecExprT<T>& a) {
  using std::sqrt;
  const ScalarExprT<T> d = dot(a, a);
  const T l = sqrt(d.v);
  return apply<T>(d, l, T(0.5 / l), T(-0.25 / (l * d.v)));
}

}  // namespace fmubif::mbs
