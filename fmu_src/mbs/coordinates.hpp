// Natural coordinates: scalar functions of q with a physical meaning. They serve as independent
// coordinates (coordinate partitioning), as the argument of drivers, and as the coordinate a
// force law acts along (spring-dampers, the shimmy damper, the shock absorber).
#pragma once

#include "mbs/system.hpp"

namespace fmubif::mbs {

// q[index] itself (used by partitioning with full pivoting).
class GeneralizedCoordinate : public Coordinate {
 public:
  GeneralizedCoordinate(std::string name, int index) : Coordinate(std::move(name)), index_(index) {}
  MBS_COORDINATE_EVALUATE
  int index() const { return index_; }

 private:
  int index_;
};

// Translation of point sj of body j along the z axis of frame fi of body i, plus an offset.
class AxialCoordinate : public Coordinate {
 public:
  AxialCoordinate(std::string name, int bi, Frame fi, int bj, Vec3 sj, double offset = 0.0)
      : Coordinate(std::move(name)), bi_(bi), bj_(bj), fi_(fi), sj_(sj), offset_(offset) {}
  MBS_COORDINATE_EVALUATE

 private:
  int bi_, bj_;
  Frame fi_;
  Vec3 sj_;
  double offset_;
};

// atan2(si . sj, ci . cj) with si, ci fixed in body i and sj, cj fixed in body j.
class AngleCoordinate : public Coordinate {
 public:
  AngleCoordinate(std::string name, int bi, Vec3 si, Vec3 ci, int bj, Vec3 sj, Vec3 cj)
      : Coordinate(std::move(name)), bi_(bi), bj_(bj), si_(si), ci_(ci), sj_(sj), cj_(cj) {}
  MBS_COORDINATE_EVALUATE
  bool angular() const override { return true; }

 private:
  int bi_, bj_;
  Vec3 si_, ci_, sj_, cj_;
};

// The rotation of frame fj (body j) relative to frame fi (body i) about their common z axis,
// positive right-handed: atan2(-xi . yj, xi . xj).
std::unique_ptr<AngleCoordinate> relative_rotation(std::string name, int bi, const Frame& fi,
                                                   int bj, const Frame& fj);

// The distance between point si of body i and point sj of body j.
class DistanceCoordinate : public Coordinate {
 public:
  DistanceCoordinate(std::string name, int bi, Vec3 si, int bj, Vec3 sj)
      : Coordinate(std::move(name)), bi_(bi), bj_(bj), si_(si), sj_(sj) {}
  MBS_COORDINATE_EVALUATE

 private:
  int bi_, bj_;
  Vec3 si_, sj_;
};

}  // namespace fmubif::mbs
