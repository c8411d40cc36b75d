// The multibody system in the augmented formulation (Haug; the paper's eqs. 1-3):
//   M(q) qdd + Phi_q^T lambda = Q_A + Q_v,     Phi(q, t) = 0,
// with q = [r_1, p_1, ..., r_nb, p_nb] (Cartesian position and Euler parameters per body; a
// flexible body appends its modal coordinates eta_b after its p_b), the Euler-parameter
// normalisation p^T p = 1 among the constraints.
//
// Coordinate partitioning: a set of independent coordinates x = C(q) (natural coordinates of the
// joints, or generalized coordinates picked by Gaussian elimination with full pivoting) is fixed
// once; for given (t, x, xd) the System solves
//   [Phi(q, t); C(q) - x] = 0           for q      (Newton, analytic Jacobian, warm-started),
//   [Phi_q; C_q] qd = [-Phi_t; xd]      for qd,
//   [M Phi_q^T; Phi_q 0][qdd; lambda] = [Q_A + Q_v; gamma]   for qdd and lambda,
// and returns xdd = C_q qdd + h_C. A model calls solve() once per derivative request.
//
// Cost: the one matrix factorised is J = [Phi_q; C_q] (n x n). The acceleration system is solved
// in the null space of Phi_q: V = J^-1 [0; I] (Phi_q V = 0, C_q V = I) and a particular
// qp = J^-1 [gamma; -h_C] give qdd = qp + V xdd with (V^T M V) xdd = V^T (Q - M qp) (ni x ni,
// Cholesky), lambda from J^T [lambda; 0] = Q - M qdd. The factorisation is kept between calls and
// reused while q stays near the q it was computed at: as a chord (simplified Newton) matrix in
// the position solve, and, with one or two steps of iterative refinement against the exact J at
// the final q, for the velocity and acceleration solves, so the results are those of a fresh
// factorisation to round-off.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "mbs/expr.hpp"

namespace fmubif::mbs {

using Eigen::MatrixXd;
using Eigen::VectorXd;

struct FlexibleModel;

// A rigid body; its frame origin is its centre of mass, `inertia` its inertia tensor there in
// body axes. A flexible body (flexible != null, see flexible/flexible_body.hpp) adds its modal
// coordinates after its 7 rigid ones; mass and inertia are then its undeformed totals.
struct Body {
  std::string name;
  double mass = 0.0;
  Mat3 inertia = Mat3::Zero();
  Vec3 r0 = Vec3::Zero();                         // initial position (an assembly guess)
  Mat3 A0 = Mat3::Identity();                     // initial orientation
  std::shared_ptr<const FlexibleModel> flexible;  // null: rigid
};

// A frame fixed in a body: origin and axes (columns) in body components.
struct Frame {
  Vec3 origin = Vec3::Zero();
  Mat3 axes = Mat3::Identity();
  Vec3 x() const { return axes.col(0); }
  Vec3 y() const { return axes.col(1); }
  Vec3 z() const { return axes.col(2); }
};

// A set of scalar holonomic constraint equations. evaluate() comes in two scalar types: double
// (values) and Dual (tangents, for exact directional derivatives); a joint writes its rows once
// as a template and declares both with MBS_CONSTRAINT_ROWS. An element without the Dual
// overload still works for values; its tangents are NaN, and solve_tangents says which.
class Constraint {
 public:
  explicit Constraint(std::string name) : name_(std::move(name)) {}
  virtual ~Constraint() = default;
  const std::string& name() const { return name_; }
  virtual int size() const = 0;
  // Fill rows[0..size()): value, Jacobian, quadratic velocity term, explicit time derivatives.
  virtual void evaluate(const Kinematics& k, ScalarExpr* rows) const = 0;
  virtual void evaluate(const KinematicsT<Dual>& k, ScalarExprT<Dual>* rows) const;
  // Whether the rows depend on a seeded parameter (a driver's motion): then the position solve
  // has a tangent of its own.
  virtual bool seeded() const { return false; }

 private:
  std::string name_;
};
#define MBS_CONSTRAINT_ROWS                                                                \
  void evaluate(const Kinematics& k, ScalarExpr* r) const override { rows<double>(k, r); } \
  void evaluate(const KinematicsT<Dual>& k, ScalarExprT<Dual>* r) const override {         \
    rows<Dual>(k, r);                                                                      \
  }                                                                                        \
  template <class T>                                                                       \
  void rows(const KinematicsT<T>& k, ScalarExprT<T>* r) const;

// A scalar function of q with a meaning (a joint angle, a stroke, a height).
class Coordinate {
 public:
  explicit Coordinate(std::string name) : name_(std::move(name)) {}
  virtual ~Coordinate() = default;
  const std::string& name() const { return name_; }
  virtual ScalarExpr evaluate(const Kinematics& k) const = 0;
  virtual ScalarExprT<Dual> evaluate(const KinematicsT<Dual>& k) const;
  virtual bool angular() const { return false; }  // residuals are wrapped to (-pi, pi]

 private:
  std::string name_;
};
#define MBS_COORDINATE_EVALUATE                                                                    \
  ScalarExpr evaluate(const Kinematics& k) const override { return value<double>(k); }             \
  ScalarExprT<Dual> evaluate(const KinematicsT<Dual>& k) const override { return value<Dual>(k); } \
  template <class T>                                                                               \
  ScalarExprT<T> value(const KinematicsT<T>& k) const;

// Generalized forces Q_A, accumulated by the force elements (T: double or Dual).
template <class T>
class GeneralizedForcesT {
 public:
  GeneralizedForcesT(VecXT<T>& Q, const KinematicsT<T>& k) : Q_(Q), k_(k) {}
  // A force F (global components) at the point s (body components) of body b; on a flexible
  // body s moves with the nearest node (body_point).
  void add_force(const KinematicsT<T>& k, int b, const Vec3& s, const Vec3T<T>& F);
  // The same at a point fixed in the floating frame (for a rigid body, add_force): e.g. the
  // resultant of gravity at the centre of mass, which the deformation modes do not move.
  void add_frame_force(const KinematicsT<T>& k, int b, const Vec3T<T>& s, const Vec3T<T>& F);
  // A force at a point s that moves in the body (a contact point; body components, depending on
  // q): on a flexible body it acts at the material point nearest s's value.
  void add_force_at(const KinematicsT<T>& k, int b, const Vec3T<T>& s, const Vec3T<T>& F);
  // A moment n (global components) on body b (on a flexible body: on its floating frame).
  void add_moment(const KinematicsT<T>& k, int b, const Vec3T<T>& n);
  // A moment n at the body point `at` (on a flexible body it also works on the nearest node's
  // elastic rotation).
  void add_moment(const KinematicsT<T>& k, int b, const Vec3T<T>& n, const Vec3& at);
  // A generalized force f conjugate to the coordinate c: Q += f * dc/dq.
  void add(const ScalarExprT<T>& c, const T& f);
  // Q += J^T F for a vector expression (a force F acting at the point e).
  void add(const VecExprT<T>& e, const Vec3T<T>& F);

 private:
  VecXT<T>& Q_;
  const KinematicsT<T>& k_;
};
using GeneralizedForces = GeneralizedForcesT<double>;

// A force element; apply() in the two scalar types like Constraint::evaluate (MBS_FORCE_APPLY).
class ForceElement {
 public:
  explicit ForceElement(std::string name) : name_(std::move(name)) {}
  virtual ~ForceElement() = default;
  const std::string& name() const { return name_; }
  virtual void apply(const Kinematics& k, GeneralizedForces& Q) = 0;
  virtual void apply(const KinematicsT<Dual>& k, GeneralizedForcesT<Dual>& Q);

 private:
  std::string name_;
};
#define MBS_FORCE_APPLY                                                                    \
  void apply(const Kinematics& k, GeneralizedForces& Q) override { forces<double>(k, Q); } \
  void apply(const KinematicsT<Dual>& k, GeneralizedForcesT<Dual>& Q) override {           \
    forces<Dual>(k, Q);                                                                    \
  }                                                                                        \
  template <class T>                                                                       \
  void forces(const KinematicsT<T>& k, GeneralizedForcesT<T>& Q);

// The result of a solve, with its diagnostics (never silently wrong numbers).
struct SolveReport {
  bool ok = true;
  int iterations = 0;     // Newton iterations of the position solve
  double residual = 0.0;  // max |Phi| after the position solve
  std::string message;    // on failure: which constraint, residual, iterations
};

struct SolverOptions {
  double tolerance = 1e-12;  // on max |residual|, scaled by max(1, |q|_inf)
  int max_iterations = 30;
};

class System {
 public:
  int add_body(Body b);
  template <class T>
  T& add_constraint(std::unique_ptr<T> c) {
    T& ref = *c;
    constraints_.push_back(std::move(c));
    return ref;
  }
  template <class T>
  T& add_force(std::unique_ptr<T> f) {
    T& ref = *f;
    forces_.push_back(std::move(f));
    return ref;
  }
  // Independent coordinates, in the order of x.
  template <class T>
  T& add_independent(std::unique_ptr<T> c) {
    T& ref = *c;
    independent_.push_back(std::move(c));
    return ref;
  }
  const Coordinate& independent(int i) const { return *independent_[i]; }

  int n_bodies() const { return static_cast<int>(bodies_.size()); }
  int n_coordinates() const { return n_coordinates_; }
  int offset(int b) const { return offsets_[b]; }                  // index of body b's r.x in q
  int n_modal() const { return n_coordinates_ - 7 * n_bodies(); }  // modal coordinates in all
  int n_constraints() const;  // including one normalisation constraint per body
  int n_independent() const { return static_cast<int>(independent_.size()); }
  const Body& body(int b) const { return bodies_[b]; }
  Body& body(int b) { return bodies_[b]; }  // e.g. to move its initial guess
  const std::vector<std::unique_ptr<Constraint>>& constraints() const { return constraints_; }

  // Generalized coordinates and velocities, and the time they belong to.
  void assemble_initial_guess();  // q from the bodies' r0, A0; qd = 0
  VectorXd& q() { return q_; }
  VectorXd& qd() { return qd_; }
  const VectorXd& q() const { return q_; }
  const VectorXd& qd() const { return qd_; }
  const VectorXd& qdd() const { return qdd_; }
  const VectorXd& lambda() const { return lambda_; }
  void set_time(double t) { t_ = t; }
  double time() const { return t_; }

  // Pick independent generalized coordinates by Gaussian elimination with full pivoting on
  // Phi_q at the current q, and register them; returns their indices into q.
  std::vector<int> choose_independent_by_pivoting();
  // Check that the independent coordinates complete Phi_q to a nonsingular square matrix at the
  // current q; false with the reason otherwise.
  bool check_independent(std::string& why);

  // The pieces of the equations at the current (q, qd, t), for tests and models.
  const Kinematics& update_kinematics();
  void constraint_values(VectorXd& Phi);
  void constraint_jacobian(MatrixXd& Phi_q);
  void constraint_gamma(VectorXd& gamma);  // needs qd
  void constraint_nu(VectorXd& nu);        // -Phi_t
  MatrixXd mass_matrix() const;
  VectorXd quadratic_velocity_forces() const;
  VectorXd applied_forces();
  double kinetic_energy() const;
  double strain_energy() const;   // 1/2 eta^T K eta over the flexible bodies
  Vec3 angular_momentum() const;  // about the global origin, global components
  VectorXd independent_values();  // C(q)
  VectorXd independent_rates();   // C_q qd

  // The derivative request: positions, velocities, accelerations for (t, x, xd).
  SolveReport solve_positions(double t, const VectorXd& x);
  SolveReport solve_velocities(const VectorXd& xd);
  SolveReport solve_accelerations(VectorXd& xdd);
  SolveReport solve(double t, const VectorXd& x, const VectorXd& xd, VectorXd& xdd);

  // Exact directional derivatives of the last solve(): call it right after a successful solve()
  // (same t, x, xd, nothing moved in between). Up to kLanes directions at once: lane l is
  // seeded by column l of dx and dxd (n_independent x L, L <= kLanes) and by lane l of the
  // Param / ParamVec3 seeds a model set in its elements (parameters); dxdd gets the tangents
  // of xdd (n_independent x L), dq(), dqd(), dqdd() those of q, qd, qdd, and elements with
  // results of their own keep their tangents (Tire::tangent). Implicit differentiation of the
  // three solves, with the solve's factorisation of J: dq = J^-1 [-Phi_p; dx],
  // dqd = J^-1 ([0; dxd] - d(J qd + [Phi_t; 0])), and the null-space solve of the differentiated
  // acceleration equations; the element functions (joints, coordinates, forces, mass matrix,
  // quadratic-velocity forces) in Dual arithmetic. Needs the null-space path (a square
  // partition); reports an element without a Dual overload (its tangents are NaN) by name.
  SolveReport solve_tangents(const MatrixXd& dx, const MatrixXd& dxd, MatrixXd& dxdd);
  const MatrixXd& dq() const { return dq_; }
  const MatrixXd& dqd() const { return dqd_; }
  const MatrixXd& dqdd() const { return dqdd_; }
  // The kinematics of the last solve_tangents in Dual, q and qd seeded by dq and dqd: a
  // Coordinate evaluated on them gives the tangents of what the model measures.
  const KinematicsT<Dual>& tangent_kinematics() const { return kin_t_; }

  SolverOptions options;
  const SolveReport& last_report() const { return report_; }
  // Factorisations of J done so far (a cost counter for tests and benchmarks).
  long factorizations() const { return factorizations_; }

 private:
  void all_rows(std::vector<ScalarExpr>& rows);  // constraints then normalisation
  // The same pieces in either scalar type (Dual: for solve_tangents).
  template <class T>
  void fill_kinematics(KinematicsT<T>& kin, const VecXT<T>& q, const VecXT<T>& qd) const;
  template <class T>
  void rows_of(const KinematicsT<T>& kin, std::vector<ScalarExprT<T>>& rows) const;
  template <class T>
  void qv_of(const VecXT<T>& q, const VecXT<T>& qd, VecXT<T>& Qv) const;
  template <class T>
  void applied_of(const KinematicsT<T>& kin, const VecXT<T>& q, const VecXT<T>& qd, VecXT<T>& Q);
  void mass_times(const VecXT<Dual>& q, const VectorXd& a, VecXT<Dual>& out) const;  // M(q) a
  void quadratic_terms(const VectorXd& v, VectorXd& h);  // rows' and coordinates' h at (q, v)
  void scatter(const ScalarExpr& e, MatrixXd& J, int row) const;
  std::string row_name(int row) const;
  void prepare();                       // size the workspace once the system is complete
  void evaluate_rows();                 // rows_ and coord_rows_ at the current (q, qd, t)
  void assemble_jacobian();             // J_ from rows_ and coord_rows_
  void factorize();                     // lu_ of J_ at q_
  bool lu_near(double distance) const;  // lu_ valid and |q - q_lu| <= distance max(1, |q|)
  // J_ X = B with lu_ of a nearby J, refined against J_ (R, D: workspace of B's shape)
  template <class BT, class XT, class RT, class DT>
  bool refined_solve(const BT& B, XT&& X, RT&& R, DT&& D);
  bool solve_refined(int cols);  // refined_solve for X_ = B_ (first cols columns)
  template <class In, class Out>
  void transposed_solve(const In& b, Out&& y);  // J^T y = b with lu_
  void assemble_mass_matrix(MatrixXd& M) const;
  void quadratic_velocity_forces(VectorXd& Qv) const;
  void applied_forces(VectorXd& Q);
  bool solve_accelerations_augmented();  // the dense (n + m) system: when J is not square

  std::vector<Body> bodies_;
  std::vector<int> offsets_;
  int n_coordinates_ = 0;
  std::vector<std::unique_ptr<Constraint>> constraints_;
  std::vector<std::unique_ptr<ForceElement>> forces_;
  std::vector<std::unique_ptr<Coordinate>> independent_;
  VectorXd q_, qd_, qdd_, lambda_;
  double t_ = 0.0;
  Kinematics kin_;
  std::vector<ScalarExpr> rows_, coord_rows_;
  MatrixXd J_;  // [Phi_q; C_q], square once partitioned
  VectorXd R_;
  // Solver workspace, sized by prepare(): no heap allocation per call for rigid bodies.
  Eigen::PartialPivLU<MatrixXd> lu_;  // of J_ at q_lu_
  VectorXd q_lu_;
  bool lu_valid_ = false;
  long factorizations_ = 0;
  MatrixXd B_, X_, Res_, D_;  // right-hand sides, solutions, residuals, corrections
  MatrixXd M_, MV_, W_;       // mass matrix, M V, V^T M V
  Eigen::LLT<MatrixXd> llt_;
  VectorXd Q_, Qv_, w_, perm_y_;
  // Tangent workspace (solve_tangents).
  bool tangent_ready_ = false;  // the last solve_accelerations left V, W, M for it
  VectorXd q_acc_, qd_acc_;     // the (q, qd) it was at
  KinematicsT<Dual> kin_t_;
  std::vector<ScalarExprT<Dual>> rows_t_, coord_rows_t_;
  VecXT<Dual> q_t_, qd_t_, Q_t_, Qv_t_, Ma_t_;
  MatrixXd dB_, dq_, dqd_, dqdd_, dRes_, dD_, dC_, dt1_, dh_C_;
  Kinematics kin_p_;  // for the polar forms of h (solve_tangents)
  std::vector<ScalarExpr> rows_p_;
  VectorXd polar_v_, polar_hp_, polar_hm_;
  SolveReport report_;
  std::string bad_force_;  // the first force element that returned a non-finite force
};

}  // namespace fmubif::mbs
