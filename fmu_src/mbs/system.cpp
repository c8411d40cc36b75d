#include "mbs/system.hpp"

#include <cmath>
#include <cstdio>

#include "mbs/coordinates.hpp"
#include "mbs/flexible/flexible_body.hpp"

namespace fmubif::mbs {

template <class T>
void GeneralizedForcesT<T>::add_force(const KinematicsT<T>& k, int b, const Vec3& s,
                                      const Vec3T<T>& F) {
  if (b != ground && k(b).shapes) add(body_point(k, b, s), F);
  else add_frame_force(k, b, Vec3T<T>(s.template cast<T>()), F);
}

template <class T>
void GeneralizedForcesT<T>::add_force_at(const KinematicsT<T>& k, int b, const Vec3T<T>& s,
                                         const Vec3T<T>& F) {
  if (b != ground && k(b).shapes)
    add(body_point(k, b, Vec3(value_of(s(0)), value_of(s(1)), value_of(s(2)))), F);
  else add_frame_force(k, b, s, F);
}

template <class T>
void GeneralizedForcesT<T>::add_frame_force(const KinematicsT<T>& k, int b, const Vec3T<T>& s,
                                            const Vec3T<T>& F) {
  if (b == ground) return;
  const int o = k(b).offset;
  Q_.template segment<3>(o) += F;
  Q_.template segment<4>(o + 3) += B_of<T>(k(b).p, s).transpose() * F;
}

template <class T>
void GeneralizedForcesT<T>::add_moment(const KinematicsT<T>& k, int b, const Vec3T<T>& n) {
  if (b == ground) return;
  const BodyStateT<T>& s = k(b);
  Q_.template segment<4>(s.offset + 3) +=
      T(2.0) * (G_of<T>(s.p).transpose() * (s.A.transpose() * n));
}

template <class T>
void GeneralizedForcesT<T>::add_moment(const KinematicsT<T>& k, int b, const Vec3T<T>& n,
                                       const Vec3& at) {
  add_moment(k, b, n);
  if (b == ground || !k(b).shapes) return;
  const BodyStateT<T>& s = k(b);
  Q_.segment(s.offset + 7, s.eta.size()) +=
      s.shapes->Psi[s.shapes->nearest(at)].transpose().template cast<T>() * (s.A.transpose() * n);
}

template <class T>
void GeneralizedForcesT<T>::add(const ScalarExprT<T>& c, const T& f) {
  for (int i = 0; i < c.n; ++i) {
    const int o = k_(c.body[i]).offset;
    Q_.template segment<7>(o) += f * c.J[i].transpose();
    if (c.Je[i].size()) Q_.segment(o + 7, c.Je[i].size()) += f * c.Je[i].transpose();
  }
}

template <class T>
void GeneralizedForcesT<T>::add(const VecExprT<T>& e, const Vec3T<T>& F) {
  for (int i = 0; i < e.n; ++i) {
    const int o = k_(e.body[i]).offset;
    Q_.template segment<7>(o) += e.J[i].transpose() * F;
    if (e.Je[i].size()) Q_.segment(o + 7, e.Je[i].cols()) += e.Je[i].transpose() * F;
  }
}

template class GeneralizedForcesT<double>;
template class GeneralizedForcesT<Dual>;

// Elements written before tangents existed: values only; their tangents are NaN, which
// solve_tangents reports with the element's name.
void Constraint::evaluate(const KinematicsT<Dual>&, ScalarExprT<Dual>* rows) const {
  for (int i = 0; i < size(); ++i) rows[i] = ScalarExprT<Dual>(), rows[i].v = Dual(std::nan(""));
}
ScalarExprT<Dual> Coordinate::evaluate(const KinematicsT<Dual>&) const {
  ScalarExprT<Dual> e;
  e.v = Dual(std::nan(""));
  return e;
}
void ForceElement::apply(const KinematicsT<Dual>& k, GeneralizedForcesT<Dual>& Q) {
  if (!k.bodies.empty())
    Q.add_frame_force(k, 0, Vec3T<Dual>::Zero(), Vec3T<Dual>::Constant(Dual(std::nan(""))));
}

namespace {

// Velocity Jacobians of node n of a flexible body over its coordinates [r, p, eta]: translation
// (global) Jt = [I, B(p, u_n), A Phi_n] with u_n = s_n + Phi_n eta, and rotation (body axes)
// Jw = [0, 2 G(p), Psi_n]; T_n = 1/2 m_n |Jt qd|^2 + 1/2 (Jw qd)^T J_n (Jw qd).
template <class T>
struct NodeJacobians {
  Vec3T<T> u;
  Eigen::Matrix<T, 3, Eigen::Dynamic> Jt, Jw;
  NodeJacobians(const FlexibleModel& f, int n, const Vec4T<T>& p, const VecXT<T>& eta) {
    const int w = 7 + f.n_modes();
    const auto Phi = f.shapes.Phi[n].template cast<T>();
    u = f.shapes.s[n].template cast<T>() + Phi * eta;
    Jt.setZero(3, w);
    Jt.template leftCols<3>().setIdentity();
    Jt.template middleCols<4>(3) = B_of<T>(p, u);
    Jt.rightCols(f.n_modes()) = A_of<T>(p) * Phi;
    Jw.setZero(3, w);
    Jw.template middleCols<4>(3) = T(2.0) * G_of<T>(p);
    Jw.rightCols(f.n_modes()) = f.shapes.Psi[n].template cast<T>();
  }
};

}  // namespace

int System::add_body(Body b) {
  offsets_.push_back(n_coordinates_);
  n_coordinates_ += 7 + (b.flexible ? b.flexible->n_modes() : 0);
  bodies_.push_back(std::move(b));
  return n_bodies() - 1;
}

int System::n_constraints() const {
  int n = n_bodies();
  for (const auto& c : constraints_) n += c->size();
  return n;
}

void System::assemble_initial_guess() {
  q_.resize(n_coordinates());
  qd_ = VectorXd::Zero(n_coordinates());
  qdd_ = VectorXd::Zero(n_coordinates());
  for (int b = 0; b < n_bodies(); ++b) {
    q_.segment<3>(offsets_[b]) = bodies_[b].r0;
    q_.segment<4>(offsets_[b] + 3) = euler_parameters(bodies_[b].A0);
    if (bodies_[b].flexible)
      q_.segment(offsets_[b] + 7, bodies_[b].flexible->n_modes()).setZero();  // undeformed
  }
}

template <class T>
void System::fill_kinematics(KinematicsT<T>& kin, const VecXT<T>& q, const VecXT<T>& qd) const {
  kin.t = t_;
  kin.bodies.resize(n_bodies());
  for (int b = 0; b < n_bodies(); ++b) {
    BodyStateT<T>& s = kin.bodies[b];
    const int o = offsets_[b];
    s.offset = o;
    s.r = q.template segment<3>(o);
    s.p = q.template segment<4>(o + 3);
    s.rd = qd.template segment<3>(o);
    s.pd = qd.template segment<4>(o + 3);
    s.A = A_of<T>(s.p);
    s.omega = T(2.0) * (E_of<T>(s.p) * s.pd);
    if (const FlexibleModel* f = bodies_[b].flexible.get()) {
      s.shapes = &f->shapes;
      s.eta = q.segment(o + 7, f->n_modes());
      s.etad = qd.segment(o + 7, f->n_modes());
    }
  }
}

const Kinematics& System::update_kinematics() {
  fill_kinematics(kin_, q_, qd_);
  return kin_;
}

template <class T>
void System::rows_of(const KinematicsT<T>& kin, std::vector<ScalarExprT<T>>& rows) const {
  rows.resize(n_constraints());
  int r = 0;
  for (const auto& c : constraints_) {
    c->evaluate(kin, &rows[r]);
    r += c->size();
  }
  for (int b = 0; b < n_bodies(); ++b, ++r) {
    const BodyStateT<T>& s = kin.bodies[b];
    ScalarExprT<T> e;
    e.v = s.p.squaredNorm() - 1.0;
    e.vd = T(2.0) * s.p.dot(s.pd);
    e.h = T(2.0) * s.pd.squaredNorm();
    Row7T<T> j = Row7T<T>::Zero();
    j.template rightCols<4>() = T(2.0) * s.p.transpose();
    e.add(b, j);
    rows[r] = e;
  }
}

void System::all_rows(std::vector<ScalarExpr>& rows) { rows_of(kin_, rows); }

void System::scatter(const ScalarExpr& e, MatrixXd& J, int row) const {
  for (int i = 0; i < e.n; ++i) {
    const int o = offsets_[e.body[i]];
    J.block<1, 7>(row, o) += e.J[i];
    if (e.Je[i].size()) J.block(row, o + 7, 1, e.Je[i].size()) += e.Je[i];
  }
}

std::string System::row_name(int row) const {
  int r = 0;
  for (const auto& c : constraints_) {
    if (row < r + c->size()) return c->name() + "[" + std::to_string(row - r) + "]";
    r += c->size();
  }
  if (row < r + n_bodies()) return "normalisation of " + bodies_[row - r].name;
  const int i = row - r - n_bodies();
  return "independent coordinate " +
         (i < n_independent() ? independent_[i]->name() : std::string("?"));
}

void System::constraint_values(VectorXd& Phi) {
  update_kinematics();
  all_rows(rows_);
  Phi.resize(rows_.size());
  for (std::size_t i = 0; i < rows_.size(); ++i) Phi(i) = rows_[i].v;
}

void System::constraint_jacobian(MatrixXd& Phi_q) {
  update_kinematics();
  all_rows(rows_);
  Phi_q = MatrixXd::Zero(rows_.size(), n_coordinates());
  for (std::size_t i = 0; i < rows_.size(); ++i) scatter(rows_[i], Phi_q, static_cast<int>(i));
}

void System::constraint_gamma(VectorXd& gamma) {
  update_kinematics();
  all_rows(rows_);
  gamma.resize(rows_.size());
  for (std::size_t i = 0; i < rows_.size(); ++i) gamma(i) = rows_[i].gamma();
}

void System::constraint_nu(VectorXd& nu) {
  update_kinematics();
  all_rows(rows_);
  nu.resize(rows_.size());
  for (std::size_t i = 0; i < rows_.size(); ++i) nu(i) = -rows_[i].t1;
}

// Rigid bodies: block diagonal, m I for r, and 4 G^T J' G + alpha p p^T for p. The term
// alpha p p^T (alpha = 4 tr(J')/3) makes M positive definite without changing qdd: with
// p^T pdd = -pd^T pd from the normalisation constraint it only shifts that constraint's
// multiplier. Flexible bodies: the node sums sum m_n Jt^T Jt + Jw^T J_n Jw (NodeJacobians; their
// translational part is positive along p already: A(p) grows with |p|).
void System::assemble_mass_matrix(MatrixXd& M) const {
  const int n = n_coordinates();
  M.setZero(n, n);
  for (int b = 0; b < n_bodies(); ++b) {
    const Body& body = bodies_[b];
    const int o = offsets_[b];
    const Vec4 p = q_.segment<4>(o + 3);
    if (const FlexibleModel* f = body.flexible.get()) {
      const int w = 7 + f->n_modes();
      const VectorXd eta = q_.segment(o + 7, f->n_modes());
      auto Mb = M.block(o, o, w, w);
      for (int k = 0; k < static_cast<int>(f->m.size()); ++k) {
        const NodeJacobians<double> nj(*f, k, p, eta);
        Mb.noalias() += f->m[k] * nj.Jt.transpose() * nj.Jt;
        Mb.noalias() += nj.Jw.transpose() * f->J[k] * nj.Jw;
      }
      continue;
    }
    const Mat34 G = G_of(p);
    M.block<3, 3>(o, o) = body.mass * Mat3::Identity();
    M.block<4, 4>(o + 3, o + 3) = 4.0 * G.transpose() * body.inertia * G +
                                  (4.0 * body.inertia.trace() / 3.0) * p * p.transpose();
  }
}

MatrixXd System::mass_matrix() const {
  MatrixXd M;
  assemble_mass_matrix(M);
  return M;
}

// Rigid bodies: Q_v = [0; 8 Gdot^T J' Gdot p]. Flexible bodies, from Lagrange's equations of the
// node sums: -sum m_n Jt^T (Jtdot qd) - [0; 4 G(pd)^T J_n w_n; 0], with
// Jtdot qd = B(pd, u) pd + 2 B(p, Phi_n etad) pd and w_n = Jw qd.
template <class T>
void System::qv_of(const VecXT<T>& q, const VecXT<T>& qd, VecXT<T>& Qv) const {
  Qv.setZero(n_coordinates());
  for (int b = 0; b < n_bodies(); ++b) {
    const int o = offsets_[b];
    const Vec4T<T> p = q.template segment<4>(o + 3), pd = qd.template segment<4>(o + 3);
    const Mat34T<T> Gd = G_of<T>(pd);
    if (const FlexibleModel* f = bodies_[b].flexible.get()) {
      const int w = 7 + f->n_modes();
      const VecXT<T> eta = q.segment(o + 7, f->n_modes()), etad = qd.segment(o + 7, f->n_modes());
      const VecXT<T> qdb = qd.segment(o, w);
      for (int k = 0; k < static_cast<int>(f->m.size()); ++k) {
        const NodeJacobians<T> nj(*f, k, p, eta);
        const Vec3T<T> h =
            B_of<T>(pd, nj.u) * pd +
            T(2.0) * (B_of<T>(p, Vec3T<T>(f->shapes.Phi[k].template cast<T>() * etad)) * pd);
        Qv.segment(o, w).noalias() -= T(f->m[k]) * (nj.Jt.transpose() * h);
        Qv.template segment<4>(o + 3).noalias() -=
            T(4.0) * (Gd.transpose() * (f->J[k].template cast<T>() * (nj.Jw * qdb)));
      }
      continue;
    }
    Qv.template segment<4>(o + 3) =
        T(8.0) * (Gd.transpose() * (bodies_[b].inertia.template cast<T>() * (Gd * p)));
  }
}

void System::quadratic_velocity_forces(VectorXd& Qv) const { qv_of(q_, qd_, Qv); }

VectorXd System::quadratic_velocity_forces() const {
  VectorXd Qv;
  quadratic_velocity_forces(Qv);
  return Qv;
}

// The force elements' generalized forces plus the flexible bodies' elastic and modal damping
// forces -K eta - D etad.
template <class T>
void System::applied_of(const KinematicsT<T>& kin, const VecXT<T>& q, const VecXT<T>& qd,
                        VecXT<T>& Q) {
  Q.setZero(n_coordinates());
  GeneralizedForcesT<T> gf(Q, kin);
  bad_force_.clear();
  for (auto& f : forces_) {
    f->apply(kin, gf);
    if (bad_force_.empty() && !Q.allFinite()) bad_force_ = f->name();
  }
  for (int b = 0; b < n_bodies(); ++b)
    if (const FlexibleModel* f = bodies_[b].flexible.get()) {
      const int ne = f->n_modes();
      Q.segment(offsets_[b] + 7, ne) -= f->K.template cast<T>() * q.segment(offsets_[b] + 7, ne) +
                                        f->D.template cast<T>() * qd.segment(offsets_[b] + 7, ne);
    }
}

void System::applied_forces(VectorXd& Q) { applied_of(kin_, q_, qd_, Q); }

VectorXd System::applied_forces() {
  VectorXd Q;
  applied_forces(Q);
  return Q;
}

double System::kinetic_energy() const {
  double T = 0.0;
  for (int b = 0; b < n_bodies(); ++b) {
    const int o = offsets_[b];
    const Vec4 p = q_.segment<4>(o + 3), pd = qd_.segment<4>(o + 3);
    if (const FlexibleModel* f = bodies_[b].flexible.get()) {
      const VectorXd eta = q_.segment(o + 7, f->n_modes()), qdb = qd_.segment(o, 7 + f->n_modes());
      for (int k = 0; k < static_cast<int>(f->m.size()); ++k) {
        const NodeJacobians<double> nj(*f, k, p, eta);
        const Vec3 v = nj.Jt * qdb, w = nj.Jw * qdb;
        T += 0.5 * f->m[k] * v.squaredNorm() + 0.5 * w.dot(f->J[k] * w);
      }
      continue;
    }
    const Vec3 w = 2.0 * G_of(p) * pd;
    T += 0.5 * bodies_[b].mass * qd_.segment<3>(o).squaredNorm() +
         0.5 * w.dot(bodies_[b].inertia * w);
  }
  return T;
}

double System::strain_energy() const {
  double V = 0.0;
  for (int b = 0; b < n_bodies(); ++b)
    if (const FlexibleModel* f = bodies_[b].flexible.get()) {
      const VectorXd eta = q_.segment(offsets_[b] + 7, f->n_modes());
      V += 0.5 * eta.dot(f->K * eta);
    }
  return V;
}

// sum m r x v + A J' omega' per rigid body; per node of a flexible body, with the node's
// rotary inertia and angular velocity w_n.
Vec3 System::angular_momentum() const {
  Vec3 H = Vec3::Zero();
  for (int b = 0; b < n_bodies(); ++b) {
    const int o = offsets_[b];
    const Vec3 r = q_.segment<3>(o);
    const Vec4 p = q_.segment<4>(o + 3), pd = qd_.segment<4>(o + 3);
    const Mat3 A = A_of(p);
    if (const FlexibleModel* f = bodies_[b].flexible.get()) {
      const VectorXd eta = q_.segment(o + 7, f->n_modes()), qdb = qd_.segment(o, 7 + f->n_modes());
      for (int k = 0; k < static_cast<int>(f->m.size()); ++k) {
        const NodeJacobians<double> nj(*f, k, p, eta);
        H += f->m[k] * (r + A * nj.u).cross(nj.Jt * qdb) + A * (f->J[k] * (nj.Jw * qdb));
      }
      continue;
    }
    H += bodies_[b].mass * r.cross(qd_.segment<3>(o)) +
         A * (bodies_[b].inertia * (2.0 * G_of(p) * pd));
  }
  return H;
}

VectorXd System::independent_values() {
  update_kinematics();
  VectorXd x(n_independent());
  for (int i = 0; i < n_independent(); ++i) x(i) = independent_[i]->evaluate(kin_).v;
  return x;
}

VectorXd System::independent_rates() {
  update_kinematics();
  VectorXd x(n_independent());
  for (int i = 0; i < n_independent(); ++i) x(i) = independent_[i]->evaluate(kin_).vd;
  return x;
}

std::vector<int> System::choose_independent_by_pivoting() {
  MatrixXd Phi_q;
  constraint_jacobian(Phi_q);
  Eigen::FullPivLU<MatrixXd> lu(Phi_q);
  const int rank = static_cast<int>(lu.rank());
  std::vector<int> chosen;
  const auto& perm = lu.permutationQ().indices();
  static const char* names[7] = {"x", "y", "z", "e0", "e1", "e2", "e3"};
  for (int k = rank; k < n_coordinates(); ++k) {
    const int j = perm(k);
    chosen.push_back(j);
    const int b = kin_.body_of(j), l = j - offsets_[b];
    const std::string local = l < 7 ? names[l] : "eta" + std::to_string(l - 7);
    add_independent(std::make_unique<GeneralizedCoordinate>(bodies_[b].name + "." + local, j));
  }
  return chosen;
}

bool System::check_independent(std::string& why) {
  const int n = n_coordinates(), nc = n_constraints();
  if (nc + n_independent() != n) {
    why = std::to_string(n) + " coordinates but " + std::to_string(nc) + " constraints and " +
          std::to_string(n_independent()) + " independent coordinates";
    return false;
  }
  MatrixXd J;
  constraint_jacobian(J);
  J.conservativeResize(n, n);
  for (int i = 0; i < n_independent(); ++i) {
    J.row(nc + i).setZero();
    scatter(independent_[i]->evaluate(kin_), J, nc + i);
  }
  Eigen::FullPivLU<MatrixXd> lu(J);
  if (lu.rank() < n) {
    why = "[Phi_q; C_q] has rank " + std::to_string(lu.rank()) + " < " + std::to_string(n) +
          ": redundant constraints or dependent choice of independent coordinates";
    return false;
  }
  return true;
}

namespace {

// Reuse thresholds of the stored factorisation, relative to max(1, |q|_inf). Near (tight): good
// for a polish step and, with refinement, for the velocity and acceleration solves (the
// refinement converges like (|dJ| |J^-1|)^k). Chord (loose): good for a simplified Newton step
// while it contracts the residual at least tenfold.
constexpr double tight_distance = 1e-8;
constexpr double chord_distance = 1e-3;
constexpr double chord_contraction = 0.1;
constexpr int max_refinements = 3;

}  // namespace

void System::prepare() {
  const int n = n_coordinates(), nc = n_constraints(), ni = n_independent();
  if (R_.size() == n && static_cast<int>(rows_.size()) == nc &&
      static_cast<int>(coord_rows_.size()) == ni && B_.rows() == n && B_.cols() == ni + 1 &&
      q_lu_.size() == n)
    return;
  R_.resize(n);
  J_.resize(n, n);
  rows_.resize(nc);
  coord_rows_.resize(ni);
  B_.resize(n, ni + 1);
  X_.resize(n, ni + 1);
  Res_.resize(n, ni + 1);
  D_.resize(n, ni + 1);
  M_.resize(n, n);
  MV_.resize(n, ni);
  W_.resize(ni, ni);
  Q_.resize(n);
  Qv_.resize(n);
  w_.resize(ni);
  perm_y_.resize(n);
  q_lu_.resize(n);
  lu_valid_ = false;
}

void System::evaluate_rows() {
  update_kinematics();
  all_rows(rows_);
  for (int i = 0; i < n_independent(); ++i) coord_rows_[i] = independent_[i]->evaluate(kin_);
}

void System::assemble_jacobian() {
  const int nc = n_constraints();
  J_.setZero();
  for (int r = 0; r < nc; ++r) scatter(rows_[r], J_, r);
  for (int i = 0; i < n_independent(); ++i) scatter(coord_rows_[i], J_, nc + i);
}

void System::factorize() {
  lu_.compute(J_);
  q_lu_ = q_;
  lu_valid_ = true;
  ++factorizations_;
}

bool System::lu_near(double distance) const {
  if (!lu_valid_ || q_lu_.size() != q_.size()) return false;
  return (q_ - q_lu_).cwiseAbs().maxCoeff() <= distance * std::max(1.0, q_.cwiseAbs().maxCoeff());
}

// J_ X = B (J_ at the current q) with lu_ of a nearby J, plus iterative refinement: each step
// removes the part of the error due to the difference of the two matrices; R and D are the
// caller's workspace (residual and correction). false when it does not converge to round-off
// (the caller then factorises J_ and solves again).
template <class BT, class XT, class RT, class DT>
bool System::refined_solve(const BT& B, XT&& X, RT&& R, DT&& D) {
  X = lu_.solve(B);
  if (q_lu_ == q_) return X.allFinite();
  double last = INFINITY;
  for (int k = 0; k < max_refinements; ++k) {
    R = B;
    R.noalias() -= J_ * X;
    D = lu_.solve(R);
    X += D;
    if (!X.allFinite()) return false;
    // Converged: the correction is at round-off, or it stagnates at the residual's own
    // round-off floor (cond(J) eps |X|, which a fresh factorisation would not improve).
    const double d = D.cwiseAbs().maxCoeff(), x = X.cwiseAbs().maxCoeff();
    if (d <= 1e-13 * x || (d <= 1e-10 * x && d > 0.3 * last)) return true;
    last = d;
  }
  return false;
}

bool System::solve_refined(int cols) {
  return refined_solve(B_.leftCols(cols), X_.leftCols(cols), Res_.leftCols(cols),
                       D_.leftCols(cols));
}

// J^T y = b with lu_ (J = P^T L U): U^T L^T P y = b, by two in-place triangular solves (Eigen's
// lu.transpose().solve() allocates temporaries).
template <class In, class Out>
void System::transposed_solve(const In& b, Out&& y) {
  y = b;
  lu_.matrixLU().transpose().template triangularView<Eigen::Lower>().solveInPlace(y);
  lu_.matrixLU().transpose().template triangularView<Eigen::UnitUpper>().solveInPlace(y);
  perm_y_ = y;
  y.noalias() = lu_.permutationP().transpose() * perm_y_;
}

SolveReport System::solve_positions(double t, const VectorXd& x) {
  prepare();
  tangent_ready_ = false;
  t_ = t;
  const int n = n_coordinates(), nc = n_constraints(), ni = n_independent();
  SolveReport rep;
  auto step = X_.col(0);  // workspace column
  // One Newton step past the tolerance: the result then sits at round-off whatever the
  // warm start was, so the derivatives do not depend on the order of the calls (a 1e-12
  // position error times the gear's stiffnesses was a 1e-6 noise in the accelerations).
  bool polished = false, chord = false;  // chord: the last step used a factorisation of another q
  double last_res = 0.0;
  for (int it = 0;; ++it) {
    evaluate_rows();
    for (int r = 0; r < nc; ++r) R_(r) = rows_[r].v;
    for (int i = 0; i < ni; ++i) {
      const double d = coord_rows_[i].v - x(i);
      R_(nc + i) = independent_[i]->angular() ? std::remainder(d, 2.0 * M_PI) : d;
    }
    int worst = 0;
    double res = R_.cwiseAbs().maxCoeff(&worst);
    for (int r = 0; r < n; ++r)
      if (!std::isfinite(R_(r))) {
        worst = r;
        res = R_(r);
        break;
      }
    const double tol = options.tolerance * std::max(1.0, q_.cwiseAbs().maxCoeff());
    rep.iterations = it;
    rep.residual = res;
    const bool finite = std::isfinite(res);
    if (finite && res <= tol) {
      if (polished) break;
      polished = true;
    }
    if (!finite || it == options.max_iterations) {
      rep.ok = false;
      char buf[320];
      std::snprintf(
          buf, sizeof buf,
          "position solve failed after %d Newton iterations: residual %.3e of %s (tolerance %.1e)",
          it, res, row_name(worst).c_str(), tol);
      rep.message = buf;
      report_ = rep;
      return rep;
    }
    // A stored factorisation serves while q is near it and it contracts the residual; the
    // polish step asks for one computed at (almost) this q, so that it converges to round-off.
    const bool contracting = !chord || res <= chord_contraction * last_res;
    chord = contracting && lu_near(polished ? tight_distance : chord_distance) && q_lu_ != q_;
    if (!chord && !(lu_valid_ && q_lu_ == q_)) {
      assemble_jacobian();
      factorize();
    }
    last_res = res;
    step.noalias() = lu_.solve(R_);
    if (!step.allFinite()) {  // singular [Phi_q; C_q]: a lock-up or an unreachable configuration
      rep.ok = false;
      char buf[320];
      std::snprintf(buf, sizeof buf,
                    "position solve failed after %d Newton iterations: singular Jacobian "
                    "[Phi_q; C_q]; residual %.3e of %s",
                    it, res, row_name(worst).c_str());
      rep.message = buf;
      report_ = rep;
      lu_valid_ = false;
      return rep;
    }
    q_ -= step;
  }
  // max |Phi| over the constraints (the coordinates' residuals are the Newton's own business)
  rep.residual = nc > 0 ? R_.head(nc).cwiseAbs().maxCoeff() : 0.0;
  assemble_jacobian();  // at the final q; lu_ is of a q at most a polish step away
  report_ = rep;
  return rep;
}

SolveReport System::solve_velocities(const VectorXd& xd) {
  const int nc = n_constraints(), ni = n_independent();
  for (int r = 0; r < nc; ++r) B_(r, 0) = -rows_[r].t1;
  B_.col(0).tail(ni) = xd;
  SolveReport rep = report_;
  bool ok = lu_near(tight_distance) && solve_refined(1);
  if (!ok) {
    factorize();
    ok = solve_refined(1);
  }
  qd_ = X_.col(0);
  if (!ok || !qd_.allFinite()) {
    rep.ok = false;
    rep.message = "velocity solve failed: singular [Phi_q; C_q]";
  }
  report_ = rep;
  return rep;
}

// The null-space solve (see the header): V = J^-1 [0; I], qp = J^-1 [gamma; -h_C] in one solve
// with ni + 1 right-hand sides; M is block diagonal per body, so M V is formed blockwise.
SolveReport System::solve_accelerations(VectorXd& xdd) {
  prepare();
  tangent_ready_ = false;
  const int n = n_coordinates(), nc = n_constraints(), ni = n_independent();
  SolveReport rep = report_;
  evaluate_rows();
  applied_forces(Q_);
  quadratic_velocity_forces(Qv_);
  Q_ += Qv_;
  bool ok = false;
  if (nc + ni == n && ni > 0) {
    assemble_jacobian();  // at this q (a caller may have moved it since the position solve)
    B_.setZero();
    for (int i = 0; i < ni; ++i) B_(nc + i, i) = 1.0;
    for (int r = 0; r < nc; ++r) B_(r, ni) = rows_[r].gamma();
    for (int i = 0; i < ni; ++i) B_(nc + i, ni) = -coord_rows_[i].h;
    ok = lu_near(tight_distance) && solve_refined(ni + 1);
    if (!ok) {
      factorize();
      ok = solve_refined(ni + 1);
    }
    if (ok) {
      const auto V = X_.leftCols(ni);
      const auto qp = X_.col(ni);
      assemble_mass_matrix(M_);
      for (int b = 0; b < n_bodies(); ++b) {
        const int o = offsets_[b], w = (b + 1 < n_bodies() ? offsets_[b + 1] : n) - o;
        MV_.middleRows(o, w).noalias() = M_.block(o, o, w, w) * V.middleRows(o, w);
      }
      W_.noalias() = V.transpose() * MV_;
      qdd_ = Q_;  // Q - M qp, blockwise
      for (int b = 0; b < n_bodies(); ++b) {
        const int o = offsets_[b], w = (b + 1 < n_bodies() ? offsets_[b + 1] : n) - o;
        qdd_.segment(o, w).noalias() -= M_.block(o, o, w, w) * qp.segment(o, w);
      }
      w_.noalias() = V.transpose() * qdd_;
      llt_.compute(W_);
      ok = llt_.info() == Eigen::Success;
      xdd.resize(ni);
      xdd = llt_.solve(w_);
      qdd_ = qp;
      qdd_.noalias() += V * xdd;
      // lambda: the constraint rows of J^T [lambda; mu] = Q - M qdd (mu = V^T (Q - M qdd) = 0)
      Qv_ = Q_;
      for (int b = 0; b < n_bodies(); ++b) {
        const int o = offsets_[b], w = (b + 1 < n_bodies() ? offsets_[b + 1] : n) - o;
        Qv_.segment(o, w).noalias() -= M_.block(o, o, w, w) * qdd_.segment(o, w);
      }
      transposed_solve(Qv_, R_);
      if (q_lu_ != q_) {  // one refinement step against the exact J^T
        Res_.col(0) = Qv_;
        Res_.col(0).noalias() -= J_.transpose() * R_;
        transposed_solve(Res_.col(0), D_.col(0));
        R_ += D_.col(0);
      }
      lambda_ = R_.head(nc);
      ok = ok && qdd_.allFinite() && xdd.allFinite() && lambda_.allFinite();
      tangent_ready_ = ok;
      q_acc_ = q_;
      qd_acc_ = qd_;
    }
  } else {
    ok = solve_accelerations_augmented();
    xdd.resize(ni);
    for (int i = 0; i < ni; ++i) {
      const ScalarExpr& c = coord_rows_[i];
      double a = c.h;
      for (int k = 0; k < c.n; ++k) {
        const int o = offsets_[c.body[k]];
        a += c.J[k].dot(qdd_.segment<7>(o));
        if (c.Je[k].size()) a += c.Je[k].dot(qdd_.segment(o + 7, c.Je[k].size()));
      }
      xdd(i) = a;
    }
    ok = ok && xdd.allFinite();
  }
  if (!ok) {
    rep.ok = false;
    rep.message = bad_force_.empty()
                      ? "acceleration solve failed: singular augmented matrix"
                      : "acceleration solve failed: non-finite force from " + bad_force_;
  }
  report_ = rep;
  return rep;
}

// [M Phi_q^T; Phi_q 0][qdd; lambda] = [Q; gamma], dense: for a system whose independent
// coordinates do not complete Phi_q to a square matrix (e.g. a free body, none at all).
bool System::solve_accelerations_augmented() {
  const int n = n_coordinates(), nc = n_constraints();
  MatrixXd K = MatrixXd::Zero(n + nc, n + nc);
  assemble_mass_matrix(M_);
  K.topLeftCorner(n, n) = M_;
  for (int r = 0; r < nc; ++r) {
    for (int i = 0; i < rows_[r].n; ++i) {
      const int o = offsets_[rows_[r].body[i]];
      K.block<1, 7>(n + r, o) = rows_[r].J[i];
      K.block<7, 1>(o, n + r) = rows_[r].J[i].transpose();
      const Eigen::RowVectorXd& je = rows_[r].Je[i];
      if (je.size()) {
        K.block(n + r, o + 7, 1, je.size()) = je;
        K.block(o + 7, n + r, je.size(), 1) = je.transpose();
      }
    }
  }
  VectorXd rhs(n + nc);
  rhs.head(n) = Q_;
  for (int r = 0; r < nc; ++r) rhs(n + r) = rows_[r].gamma();
  Eigen::PartialPivLU<MatrixXd> lu(K);
  const VectorXd sol = lu.solve(rhs);
  qdd_ = sol.head(n);
  lambda_ = sol.tail(nc);
  return sol.allFinite();
}

SolveReport System::solve(double t, const VectorXd& x, const VectorXd& xd, VectorXd& xdd) {
  SolveReport rep = solve_positions(t, x);
  if (!rep.ok) return rep;
  rep = solve_velocities(xd);
  if (!rep.ok) return rep;
  return solve_accelerations(xdd);
}
// ---- Tangents -------------------------------------------------------------------------------

namespace {

// Lane l of a Dual's tangent into row `row` of a matrix with L columns.
template <class M>
void lanes_to(const Dual& d, M&& out, int row, int L) {
  out.row(row) = d.derivatives().head(L).transpose();
}
Dual seeded_dual(double v, const MatrixXd& tangents, int row) {
  Lanes d = Lanes::Zero();
  d.head(tangents.cols()) = tangents.row(row).transpose();
  return Dual(v, d);
}
// sum_k J_k a_k + h of an expression (its second time derivative for accelerations a).
Dual second_derivative(const ScalarExprT<Dual>& e, const std::vector<int>& offsets,
                       const VectorXd& a) {
  Dual s = e.h + e.t2;
  for (int k = 0; k < e.n; ++k) {
    const int o = offsets[e.body[k]];
    for (int j = 0; j < 7; ++j) s += e.J[k](j) * a(o + j);
    for (int j = 0; j < e.Je[k].size(); ++j) s += e.Je[k](j) * a(o + 7 + j);
  }
  return s;
}

}  // namespace

// M(q) a in Dual, blockwise: rigid 4 G^T J' G + alpha p p^T (see mass_matrix), flexible the
// node sums m Jt^T Jt + Jw^T J Jw.
void System::mass_times(const VecXT<Dual>& q, const VectorXd& a, VecXT<Dual>& out) const {
  out.setZero(n_coordinates());
  for (int b = 0; b < n_bodies(); ++b) {
    const Body& body = bodies_[b];
    const int o = offsets_[b];
    const Vec4T<Dual> p = q.segment<4>(o + 3);
    if (const FlexibleModel* f = body.flexible.get()) {
      const int w = 7 + f->n_modes();
      const VecXT<Dual> eta = q.segment(o + 7, f->n_modes()), ab = a.segment(o, w).cast<Dual>();
      for (int k = 0; k < static_cast<int>(f->m.size()); ++k) {
        const NodeJacobians<Dual> nj(*f, k, p, eta);
        const Vec3T<Dual> vt = nj.Jt * ab, vw = nj.Jw * ab;
        out.segment(o, w) += Dual(f->m[k]) * (nj.Jt.transpose() * vt) +
                             nj.Jw.transpose() * (f->J[k].cast<Dual>() * vw);
      }
      continue;
    }
    const Mat34T<Dual> G = G_of<Dual>(p);
    const Vec4T<Dual> ap = a.segment<4>(o + 3).cast<Dual>();
    out.segment<3>(o) = (body.mass * a.segment<3>(o)).cast<Dual>();
    out.segment<4>(o + 3) = Dual(4.0) * (G.transpose() * (body.inertia.cast<Dual>() * (G * ap))) +
                            Dual(4.0 * body.inertia.trace() / 3.0) * (p * p.dot(ap));
  }
}

// h of the constraint rows and of the independent coordinates at (q, v).
void System::quadratic_terms(const VectorXd& v, VectorXd& h) {
  const int nc = n_constraints(), ni = n_independent();
  fill_kinematics(kin_p_, q_, v);
  rows_of(kin_p_, rows_p_);
  h.resize(nc + ni);
  for (int r = 0; r < nc; ++r) h(r) = rows_p_[r].h;
  for (int i = 0; i < ni; ++i) h(nc + i) = independent_[i]->evaluate(kin_p_).h;
}

SolveReport System::solve_tangents(const MatrixXd& dx, const MatrixXd& dxd, MatrixXd& dxdd) {
  const int n = n_coordinates(), nc = n_constraints(), ni = n_independent(),
            L = static_cast<int>(dx.cols());
  SolveReport rep = report_;
  auto fail = [&](std::string why) {
    rep.ok = false;
    rep.message = "tangent solve failed: " + why;
    return rep;
  };
  if (!tangent_ready_ || q_ != q_acc_ || qd_ != qd_acc_)
    return fail("call right after a successful solve() with a square partition");
  if (L > kLanes || dx.rows() != ni || dxd.rows() != ni || dxd.cols() != L)
    return fail("dx, dxd must be n_independent x L with L <= " + std::to_string(kLanes));
  auto solve_J = [&](MatrixXd& X) {  // J_ X = dB_ with the solve's factorisation
    if (refined_solve(dB_, X, dRes_, dD_)) return true;
    factorize();
    return refined_solve(dB_, X, dRes_, dD_);
  };
  auto element_names = [&]() {
    std::string names = bad_force_.empty() ? "" : bad_force_;
    return names.empty()
               ? std::string("an element without a Dual overload (joint, coordinate or law)")
               : names;
  };
  // Positions: [Phi(q, t, p); C(q) - x] = 0, so J dq = [-Phi_p dp; dx]. Only a seeded
  // constraint (a driver's motion) has Phi_p, and Phi_t tangents for the velocities.
  dB_.setZero(n, L);
  dB_.bottomRows(ni) = dx;
  dt1_.setZero(nc, L);
  q_t_ = q_.cast<Dual>();
  qd_t_ = qd_.cast<Dual>();
  bool kin_filled = false;
  for (int c = 0, r = 0; c < static_cast<int>(constraints_.size());
       r += constraints_[c]->size(), ++c) {
    if (!constraints_[c]->seeded()) continue;
    if (!kin_filled) fill_kinematics(kin_t_, q_t_, qd_t_), kin_filled = true;
    rows_t_.resize(std::max<std::size_t>(rows_t_.size(), constraints_[c]->size()));
    constraints_[c]->evaluate(kin_t_, rows_t_.data());
    for (int i = 0; i < constraints_[c]->size(); ++i) {
      dB_.row(r + i) = -rows_t_[i].v.derivatives().head(L).transpose();
      dt1_.row(r + i) = rows_t_[i].t1.derivatives().head(L).transpose();
    }
  }
  if (!dB_.allFinite()) return fail("non-finite tangents from " + element_names());
  if (!solve_J(dq_)) return fail("singular [Phi_q; C_q]");
  // Velocities: J dqd = [-(Phi_q qd)_q dq - dPhi_t; dxd - (C_q qd)_q dq]. (Phi_q qd)_q dq is the
  // polar form of the rows' quadratic velocity term h(q, v) = (Phi_q v)_q v, a quadratic form in
  // v: (h(qd + s dq) - h(qd - s dq)) / 4s, exact up to round-off (s = |qd| / |dq| keeps the two
  // terms of one size); two double row evaluations per lane that moves q, far cheaper than one
  // in Dual.
  dB_.topRows(nc) = -dt1_;
  dB_.bottomRows(ni) = dxd;
  const double qdn = qd_.cwiseAbs().maxCoeff();
  for (int l = 0; l < L && qdn > 0.0; ++l) {
    const double dn = dq_.col(l).cwiseAbs().maxCoeff();
    if (dn == 0.0) continue;
    const double sc = qdn / dn;
    polar_v_ = qd_ + sc * dq_.col(l);
    quadratic_terms(polar_v_, polar_hp_);
    polar_v_ = qd_ - sc * dq_.col(l);
    quadratic_terms(polar_v_, polar_hm_);
    dB_.col(l) -= (polar_hp_ - polar_hm_) / (4.0 * sc);
  }
  if (!solve_J(dqd_)) return fail("singular [Phi_q; C_q]");
  for (int i = 0; i < n; ++i) q_t_(i) = seeded_dual(q_(i), dq_, i);
  coord_rows_t_.resize(ni);
  // Accelerations: r1 = M qdd + Phi_q^T lambda - Q, r2 = Phi_q qdd + h + t2 (= Phi_q qdd - gamma)
  // vanish; with q, qd seeded their tangents give [M Phi_q^T; Phi_q 0][dqdd; dlambda] = -[r1; r2].
  for (int i = 0; i < n; ++i) qd_t_(i) = seeded_dual(qd_(i), dqd_, i);
  fill_kinematics(kin_t_, q_t_, qd_t_);
  // The rows in Dual only when some lane moves q (or a seeded driver has t2 tangents): with q
  // fixed, Phi_q has no tangent and that of h is its polar form 2 (Phi_q qd)_q dqd, two double
  // row evaluations per lane. So a pass of velocity and force-parameter lanes skips the costly
  // Dual Jacobians (see README: group the lanes).
  const bool moves_q = kin_filled || !dq_.isZero(0.0);
  if (moves_q) {
    rows_of(kin_t_, rows_t_);
    for (int i = 0; i < ni; ++i) coord_rows_t_[i] = independent_[i]->evaluate(kin_t_);
  }
  applied_of(kin_t_, q_t_, qd_t_, Q_t_);
  qv_of(q_t_, qd_t_, Qv_t_);
  mass_times(q_t_, qdd_, Ma_t_);
  Ma_t_ -= Q_t_ + Qv_t_;  // r1 without Phi_q^T lambda
  if (moves_q)
    for (int r = 0; r < nc; ++r)
      for (int k = 0; k < rows_t_[r].n; ++k) {
        const int o = offsets_[rows_t_[r].body[k]];
        for (int j = 0; j < 7; ++j) Ma_t_(o + j) += rows_t_[r].J[k](j) * lambda_(r);
        for (int j = 0; j < rows_t_[r].Je[k].size(); ++j)
          Ma_t_(o + 7 + j) += rows_t_[r].Je[k](j) * lambda_(r);
      }
  dC_.resize(n, L);  // -r1 tangents
  for (int i = 0; i < n; ++i) dC_.row(i) = -Ma_t_(i).derivatives().head(L).transpose();
  dB_.setZero(n, L);
  dh_C_.setZero(ni, L);  // tangents of C_q qdd + h_C at fixed qdd
  if (moves_q) {
    for (int r = 0; r < nc; ++r)
      dB_.row(r) = -second_derivative(rows_t_[r], offsets_, qdd_).derivatives().head(L).transpose();
    for (int i = 0; i < ni; ++i)
      dh_C_.row(i) =
          second_derivative(coord_rows_t_[i], offsets_, qdd_).derivatives().head(L).transpose();
  } else {
    for (int l = 0; l < L && qdn > 0.0; ++l) {
      const double dn = dqd_.col(l).cwiseAbs().maxCoeff();
      if (dn == 0.0) continue;
      const double sc = qdn / dn;
      polar_v_ = qd_ + sc * dqd_.col(l);
      quadratic_terms(polar_v_, polar_hp_);
      polar_v_ = qd_ - sc * dqd_.col(l);
      quadratic_terms(polar_v_, polar_hm_);
      dB_.col(l).head(nc) = -(polar_hp_.head(nc) - polar_hm_.head(nc)) / (2.0 * sc);
      dh_C_.col(l) = (polar_hp_.tail(ni) - polar_hm_.tail(ni)) / (2.0 * sc);
    }
  }
  if (!dB_.allFinite() || !dC_.allFinite())
    return fail("non-finite tangents from " + element_names());
  if (!solve_J(dqdd_)) return fail("singular [Phi_q; C_q]");  // a0 = J^-1 [-r2; 0]
  // dqdd = a0 + V c, (V^T M V) c = V^T (-r1 - M a0); V, W = V^T M V and M from the solve.
  const auto V = X_.leftCols(ni);
  for (int b = 0; b < n_bodies(); ++b) {
    const int o = offsets_[b], w = (b + 1 < n_bodies() ? offsets_[b + 1] : n) - o;
    dC_.middleRows(o, w).noalias() -= M_.block(o, o, w, w) * dqdd_.middleRows(o, w);
  }
  const MatrixXd c = llt_.solve(V.transpose() * dC_);
  dqdd_.noalias() += V * c;
  // xdd = C_q qdd + h_C: tangent at fixed qdd plus C_q dqdd.
  dxdd.resize(ni, L);
  for (int i = 0; i < ni; ++i) {
    dxdd.row(i) = dh_C_.row(i);
    const ScalarExpr& cr = coord_rows_[i];
    for (int k = 0; k < cr.n; ++k) {
      const int o = offsets_[cr.body[k]];
      dxdd.row(i) += cr.J[k] * dqdd_.middleRows<7>(o);
      if (cr.Je[k].size()) dxdd.row(i) += cr.Je[k] * dqdd_.middleRows(o + 7, cr.Je[k].size());
    }
  }
  if (!dxdd.allFinite()) return fail("non-finite tangents from " + element_names());
  report_ = rep;
  return rep;
}

template void System::fill_kinematics<double>(KinematicsT<double>&, const VecXT<double>&,
                                              const VecXT<double>&) const;
template void System::fill_kinematics<Dual>(KinematicsT<Dual>&, const VecXT<Dual>&,
                                            const VecXT<Dual>&) const;

}  // namespace fmubif::mbs
