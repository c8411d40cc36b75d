// Joints: holonomic constraint equations with analytic Jacobians and gamma, built from the
// expressions of expr.hpp. Joint frames are given in body components (see Frame). Each joint
// writes its rows once, as a template over the scalar (MBS_CONSTRAINT_ROWS), for values and
// for tangents.
#pragma once

#include "mbs/coordinates.hpp"
#include "mbs/system.hpp"

namespace fmubif::mbs {

// Two body points coincide (3 equations).
class SphericalJoint : public Constraint {
 public:
  SphericalJoint(std::string name, int bi, Vec3 si, int bj, Vec3 sj)
      : Constraint(std::move(name)), bi_(bi), bj_(bj), si_(si), sj_(sj) {}
  int size() const override { return 3; }
  MBS_CONSTRAINT_ROWS

 private:
  int bi_, bj_;
  Vec3 si_, sj_;
};

// Spherical joint plus two perpendicularities: rotation about the common z axis only (5).
class RevoluteJoint : public Constraint {
 public:
  RevoluteJoint(std::string name, int bi, Frame fi, int bj, Frame fj)
      : Constraint(std::move(name)), bi_(bi), bj_(bj), fi_(fi), fj_(fj) {}
  int size() const override { return 5; }
  MBS_CONSTRAINT_ROWS

 private:
  int bi_, bj_;
  Frame fi_, fj_;
};

// Rotation about and translation along the common z axis (4).
class CylindricalJoint : public Constraint {
 public:
  CylindricalJoint(std::string name, int bi, Frame fi, int bj, Frame fj)
      : Constraint(std::move(name)), bi_(bi), bj_(bj), fi_(fi), fj_(fj) {}
  int size() const override { return 4; }
  MBS_CONSTRAINT_ROWS

 protected:
  int bi_, bj_;
  Frame fi_, fj_;
};

// Translation along the common z axis only (5).
class TranslationalJoint : public CylindricalJoint {
 public:
  using CylindricalJoint::CylindricalJoint;
  int size() const override { return 5; }
  MBS_CONSTRAINT_ROWS
};

// The two frames coincide (6).
class FixedJoint : public Constraint {
 public:
  FixedJoint(std::string name, int bi, Frame fi, int bj, Frame fj)
      : Constraint(std::move(name)), bi_(bi), bj_(bj), fi_(fi), fj_(fj) {}
  int size() const override { return 6; }
  MBS_CONSTRAINT_ROWS

 private:
  int bi_, bj_;
  Frame fi_, fj_;
};

// Spherical joint plus perpendicular cross axes ai (on body i) and aj (on body j) (4).
class UniversalJoint : public Constraint {
 public:
  UniversalJoint(std::string name, int bi, Vec3 si, Vec3 ai, int bj, Vec3 sj, Vec3 aj)
      : Constraint(std::move(name)), bi_(bi), bj_(bj), si_(si), ai_(ai), sj_(sj), aj_(aj) {}
  int size() const override { return 4; }
  MBS_CONSTRAINT_ROWS

 private:
  int bi_, bj_;
  Vec3 si_, ai_, sj_, aj_;
};

// A point of body i stays on the z axis of frame fj of body j (a bearing) (2).
class PointOnLine : public Constraint {
 public:
  PointOnLine(std::string name, int bi, Vec3 si, int bj, Frame fj)
      : Constraint(std::move(name)), bi_(bi), bj_(bj), si_(si), fj_(fj) {}
  int size() const override { return 2; }
  MBS_CONSTRAINT_ROWS

 private:
  int bi_, bj_;
  Vec3 si_;
  Frame fj_;
};

// A point of body i stays on a curve of body j (a bearing between flexible bodies) (2): the z
// axis of frame fj through the listed nodes of j, deformed with them; between two nodes the
// curve's transverse displacement is the cubic Hermite interpolation of the nodes'
// displacements and slopes (theta x z), the beam elements' own shape functions. The point's
// place along the curve is its projection on the frame's axis (small deformation); rows are
// the offsets along the frame's x and y. With a rigid body j, or undeformed, it is PointOnLine.
class PointOnCurve : public Constraint {
 public:
  PointOnCurve(std::string name, int bi, Vec3 si, int bj, Frame fj, std::vector<int> nodes)
      : Constraint(std::move(name)), bi_(bi), bj_(bj), si_(si), fj_(fj), nodes_(std::move(nodes)) {}
  int size() const override { return 2; }
  MBS_CONSTRAINT_ROWS

 private:
  int bi_, bj_;
  Vec3 si_;
  Frame fj_;
  std::vector<int> nodes_;  // of body j, in order along fj's z axis
};

// Imposed motion: coordinate(q) = f0 + f1 t + f2 t^2 / 2 (1). Angular coordinates are compared
// modulo 2 pi.
struct Motion {
  Param f0 = 0.0, f1 = 0.0, f2 = 0.0;  // seedable (e.g. a speed)
  template <class T>
  T value(double t) const {
    return f0.as<T>() + f1.as<T>() * t + f2.as<T>() * (0.5 * t * t);
  }
  template <class T>
  T rate(double t) const {
    return f1.as<T>() + f2.as<T>() * t;
  }
  double value(double t) const { return value<double>(t); }
  double rate(double t) const { return rate<double>(t); }
  bool seeded() const { return !f0.d.isZero() || !f1.d.isZero() || !f2.d.isZero(); }
};

class Driver : public Constraint {
 public:
  Driver(std::string name, std::unique_ptr<Coordinate> c, Motion m)
      : Constraint(std::move(name)), motion(m), coordinate_(std::move(c)) {}
  int size() const override { return 1; }
  MBS_CONSTRAINT_ROWS
  bool seeded() const override { return motion.seeded(); }
  Motion motion;  // may be changed between solves (e.g. the runway speed)

 private:
  std::unique_ptr<Coordinate> coordinate_;
};

}  // namespace fmubif::mbs
