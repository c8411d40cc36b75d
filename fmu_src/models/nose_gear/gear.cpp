#include "models/nose_gear/gear.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "mbs/flexible/beam.hpp"
#include "mbs/flexible/craig_bampton.hpp"

namespace fmubif::gear {

using namespace mbs;

namespace {

// The strokes over which the two bearings stay inside one element each (README: "Meshes"): the
// point-on-curve rows are only C1 where a bearing crosses a node.
constexpr double kStrokeLow = -0.01, kStrokeHigh = 0.45;
constexpr double kElement = 0.1;  // m, longest element away from the bearing segments

double tube_mass(double rho, double D, double t, double L) {
  return rho * M_PI / 4 * (D * D - (D - 2 * t) * (D - 2 * t)) * L;
}

Frame axes(const Vec3& origin, const Mat3& A = Mat3::Identity()) {
  Frame f;
  f.origin = origin;
  f.axes = A;
  return f;
}

// Hinge frame: joint z along the body's y axis.
Frame hinge_y(const Vec3& origin) {
  Mat3 A;
  A.col(0) = Vec3(1, 0, 0);
  A.col(1) = Vec3(0, 0, -1);
  A.col(2) = Vec3(0, 1, 0);
  return axes(origin, A);
}

Mat3 rake_rotation(double rake) {
  return Eigen::AngleAxisd(rake, Vec3::UnitY()).toRotationMatrix();
}

// Positions in the strut frame (origin at the housing, z along the strut, x forward) for a given
// stroke.
struct Layout {
  Vec3 upper_hinge, lower_hinge, apex, axle, wheel;
  double cylinder_bottom, piston_top, piston_bottom, piston_lug;  // z on the axis
};

Layout layout(const Structure& s, double stroke) {
  Layout l;
  l.cylinder_bottom = -s.cylinder_length;
  l.piston_top = -s.cylinder_length + s.bearing_spacing + stroke;
  l.piston_bottom = l.piston_top - s.piston_length;
  l.piston_lug = l.piston_top - s.piston_length / 2 + s.link_lower_z;
  l.upper_hinge = Vec3(s.link_radius, 0, -s.cylinder_length / 2 + s.link_upper_z);
  l.lower_hinge = Vec3(s.link_radius, 0, l.piston_lug);
  const double half = (l.upper_hinge.z() - l.lower_hinge.z()) / 2;
  const double reach = std::sqrt(std::max(s.link_length * s.link_length - half * half, 0.0));
  l.apex = Vec3(s.link_radius + reach, 0, (l.upper_hinge.z() + l.lower_hinge.z()) / 2);
  l.wheel = Vec3(-s.trail, 0, l.piston_bottom);
  l.axle = Vec3(-s.trail / 2, 0, l.piston_bottom);
  return l;
}

// A straight member on the strut axis from z_top down to z_bottom with nodes at the given keys;
// every segment is cut into elements of at most kElement, except `single` (the segment starting at
// that key going down), which stays one element so a bearing sliding in it never crosses a node.
struct AxisMesh {
  BeamMesh mesh;
  std::vector<double> keys;  // descending
  std::vector<int> key_nodes;
  std::vector<int> ascending;  // all nodes, increasing z (the curve of a bearing)
  int node(double z) const {
    for (std::size_t i = 0; i < keys.size(); ++i)
      if (std::fabs(keys[i] - z) < 1e-12) return key_nodes[i];
    throw std::logic_error("no mesh node at that key");
  }
};

AxisMesh axis_mesh(std::vector<double> keys, double single, const Section& sec,
                   const Material& mat) {
  std::sort(keys.begin(), keys.end(), std::greater<>());
  keys.erase(std::unique(keys.begin(), keys.end(),
                         [](double a, double b) { return std::fabs(a - b) < 1e-9; }),
             keys.end());
  AxisMesh m;
  m.keys = keys;
  m.key_nodes.push_back(m.mesh.add_node(Vec3(0, 0, keys[0])));
  for (std::size_t i = 1; i < keys.size(); ++i) {
    const double dz = keys[i - 1] - keys[i];
    const int n = std::fabs(keys[i - 1] - single) < 1e-9
                      ? 1
                      : std::max(1, static_cast<int>(std::ceil(dz / kElement - 1e-9)));
    m.key_nodes.push_back(
        m.mesh.add_line(m.key_nodes.back(), Vec3(0, 0, keys[i]), n, sec, mat, Vec3::UnitX()));
  }
  for (int n = m.mesh.n_nodes() - 1; n >= 0; --n)
    m.ascending.push_back(n);  // add_line numbers downwards
  return m;
}

// Craig-Bampton with the listed (node, dofs) as boundary, normal modes, rigid modes dropped.
// Damping D = 2 zeta omega + beta K (Rayleigh): zeta for the modes that matter, beta so that the
// stiff constraint modes of a coarse mesh (kHz to tens of kHz) decay instead of ringing, which
// keeps a stiff integrator's steps long.
std::shared_ptr<const FlexibleModel> reduce(
    const BeamMesh& mesh, const std::vector<std::pair<int, std::vector<int>>>& boundary,
    int normal_modes, double zeta, double beta, DeformationModes* out) {
  std::vector<int> b;
  for (const auto& [node, dofs] : boundary)
    for (int d : dofs) b.push_back(6 * node + d);
  std::sort(b.begin(), b.end());
  const DeformationModes modes =
      deformation_modes(craig_bampton(mesh.stiffness(), mesh.mass(), b, normal_modes));
  *out = modes;
  auto model = std::make_shared<FlexibleModel>(*make_flexible_model(mesh, modes, zeta));
  model->D += beta * model->K;
  return model;
}

const std::vector<int> kAll{0, 1, 2, 3, 4, 5}, kTransverse{0, 1}, kTranslations{0, 1, 2},
    kHinge{0, 1, 2, 3, 5};

// atan2(si . sj, ci . cj) with the vectors of body i turning with its node nearest at_i, those of
// body j with its node nearest at_j (AngleCoordinate uses the floating frames' axes).
class NodeAngle : public Coordinate {
 public:
  NodeAngle(std::string name, int bi, Vec3 si, Vec3 ci, Vec3 at_i, int bj, Vec3 sj, Vec3 cj,
            Vec3 at_j)
      : Coordinate(std::move(name)),
        bi_(bi),
        bj_(bj),
        si_(si),
        ci_(ci),
        ai_(at_i),
        sj_(sj),
        cj_(cj),
        aj_(at_j) {}
  MBS_COORDINATE_EVALUATE  // double for values, Dual for the tangents (NoseGearSystem::jacobian)
      bool
      angular() const override {
    return true;
  }

 private:
  int bi_, bj_;
  Vec3 si_, ci_, ai_, sj_, cj_, aj_;
};

template <class T>
ScalarExprT<T> NodeAngle::value(const KinematicsT<T>& k) const {
  const ScalarExprT<T> s = dot(body_vector(k, bi_, si_, ai_), body_vector(k, bj_, sj_, aj_));
  const ScalarExprT<T> c = dot(body_vector(k, bi_, ci_, ai_), body_vector(k, bj_, cj_, aj_));
  return mbs::atan2(s, c);
}
template ScalarExprT<double> NodeAngle::value<double>(const KinematicsT<double>&) const;
template ScalarExprT<Dual> NodeAngle::value<Dual>(const KinematicsT<Dual>&) const;

// Rotation of body j's node frame relative to body i's about their common z axis.
std::unique_ptr<NodeAngle> node_rotation(std::string name, int bi, const Mat3& Ai, Vec3 at_i,
                                         int bj, Vec3 at_j) {
  return std::make_unique<NodeAngle>(std::move(name), bi, Vec3(-Ai.col(0)), Vec3(Ai.col(0)), at_i,
                                     bj, Vec3::UnitY(), Vec3::UnitX(), at_j);
}

const char* const kBodyNames[n_body_ids] = {"airframe",   "cylinder", "piston", "upper_link",
                                            "lower_link", "axle",     "wheel",  "runway"};

// The members' beam meshes, drawn at full extension in strut axes (README: "Meshes"), with the
// nodes that the joints and forces load.
struct Meshes {
  Layout l;
  // The bearings' one-element segments: [cyl_lo, cyl_hi] on the cylinder, below pis_hi on the
  // piston.
  double cyl_hi, cyl_lo, pis_hi;
  AxisMesh cylinder, piston;
  BeamMesh upper, lower;
  int u0, u1, w0, w1;  // link ends: hinge, apex (upper, lower)
};

// Throws std::invalid_argument when the link hinges do not fit beside the bearings' travel.
Meshes draw_meshes(const Structure& s) {
  Meshes g;
  const Layout l = layout(s, 0.0);
  g.l = l;
  const Material steel = Material::isotropic(s.steel_modulus, 0.3, s.steel_density);
  const Material alu = Material::isotropic(s.aluminium_modulus, 0.33, s.aluminium_density);
  const double Lc = s.cylinder_length;
  const double z_lug_c = l.upper_hinge.z();
  // Cylinder: the piston top slides in [cyl_lo, cyl_hi] for strokes kStrokeLow..kStrokeHigh.
  const double cyl_hi = l.piston_top + kStrokeHigh, cyl_lo = l.piston_top + kStrokeLow;
  // Piston (drawn at stroke 0): the cylinder bottom slides down from pis_hi to the next key node.
  const double pis_hi = l.cylinder_bottom - kStrokeLow;
  if (!(z_lug_c < cyl_lo || z_lug_c > cyl_hi) || !(z_lug_c > -Lc) || !(cyl_hi < 0))
    throw std::invalid_argument(
        "the upper link hinge must lie on the cylinder outside the upper bearing's travel");
  if (!(l.piston_lug < pis_hi && l.piston_lug > l.piston_bottom) || !(pis_hi < l.piston_top))
    throw std::invalid_argument(
        "the lower link hinge must lie on the piston below the lower bearing's travel");
  g.cyl_hi = cyl_hi;
  g.cyl_lo = cyl_lo;
  g.pis_hi = pis_hi;
  auto tube = [](double D, double t) { return Section::tube(D / 2, D / 2 - t, 0.3); };

  g.cylinder = axis_mesh({0.0, cyl_hi, cyl_lo, z_lug_c, -Lc}, cyl_hi,
                         tube(s.cylinder_diameter, s.cylinder_wall), steel);
  const double rc2 = s.collar_radius * s.collar_radius;
  g.cylinder.mesh.add_point_mass(
      g.cylinder.node(z_lug_c), s.collar_mass,
      Vec3(s.collar_mass * rc2 / 2, s.collar_mass * rc2 / 2, s.collar_mass * rc2).asDiagonal());
  g.piston = axis_mesh({l.piston_top, pis_hi, l.piston_lug, l.piston_bottom}, pis_hi,
                       tube(s.piston_diameter, s.piston_wall), steel);

  // Torque links: hinge end, two interior nodes, far end.
  const Section link_sec = Section::rectangle(s.link_thickness, s.link_width, 0.33);
  g.u0 = g.upper.add_node(l.upper_hinge);
  g.u1 = g.upper.add_line(g.u0, l.apex, 3, link_sec, alu, Vec3::UnitY());
  g.w0 = g.lower.add_node(l.lower_hinge);
  g.w1 = g.lower.add_line(g.w0, l.apex, 3, link_sec, alu, Vec3::UnitY());
  return g;
}

}  // namespace

Masses masses(const Structure& s) {
  return {tube_mass(s.steel_density, s.cylinder_diameter, s.cylinder_wall, s.cylinder_length),
          tube_mass(s.steel_density, s.piston_diameter, s.piston_wall, s.piston_length),
          s.aluminium_density * s.link_width * s.link_thickness * s.link_length};
}

double gas_spring_load(const Structure& s, const Forces& f) {
  const Masses m = masses(s);
  return f.Fz + s.g * (s.airframe_mass + m.cylinder + s.collar_mass + m.link);
}

double static_stroke(const Structure& s, const Forces& f) {
  const double W = gas_spring_load(s, f);
  return f.gas_V0 / f.gas_area * (1.0 - std::pow(f.gas_p0 * f.gas_area / W, 1.0 / f.gas_n));
}

double static_height(const Structure& s, const Forces& f, double stroke) {
  const Masses m = masses(s);
  const double total = f.Fz + s.g * (s.airframe_mass + m.cylinder + s.collar_mass + m.piston +
                                     2 * m.link + s.axle_mass + s.wheel_mass);
  const Vec3 w = rake_rotation(s.rake) * layout(s, stroke).wheel;
  return s.wheel_radius - total / f.tire_kz - w.z();
}

// The four flexible members, reduced: what the constructor's later steps attach to.
struct NoseGearSystem::Members {
  Layout l;  // the drawing: full extension, strut axes
  std::shared_ptr<const FlexibleModel> model[n_body_ids];  // null for the rigid bodies
  DeformationModes modes[n_body_ids];
  std::vector<int> cylinder_curve, piston_curve;  // the bearings' curves (AxisMesh::ascending)
  // A point of the drawing in the frame of flexible body `id`.
  Vec3 at(int id, const Vec3& x) const { return model[id]->frame_point(x); }
};

NoseGearSystem::NoseGearSystem(const Structure& s) : s_(s) {
  const Members m = reduce_members();
  add_bodies(m);
  add_joints(m);
  add_independent_coordinates(m);
  add_measures(m);
  add_forces(m);
  assemble_guess(0.3);
}

NoseGearSystem::Members NoseGearSystem::reduce_members() const {
  const Structure& s = s_;
  const Meshes g = draw_meshes(s);
  const AxisMesh &cyl = g.cylinder, &pis = g.piston;
  const Layout& l = g.l;
  const double Lc = s.cylinder_length, z_lug_c = l.upper_hinge.z();
  Members m;
  m.l = l;
  // Boundary: the dofs through which joints and forces load each member (the static response to
  // those loads is then exact with no normal modes). The housing carries the damper moment, the
  // lug nodes the link forces at their offset, the bearing nodes transverse forces only.
  const int nm = s.normal_modes;
  const double z = s.modal_damping, beta = s.stiffness_damping;
  m.model[CYLINDER] = reduce(cyl.mesh,
                             {{cyl.node(0.0), kAll},
                              {cyl.node(z_lug_c), kAll},
                              {cyl.node(-Lc), kTransverse},
                              {cyl.node(g.cyl_hi), kTransverse},
                              {cyl.node(g.cyl_lo), kTransverse}},
                             nm, z, beta, &m.modes[CYLINDER]);
  m.model[PISTON] = reduce(pis.mesh,
                           {{pis.node(l.piston_top), kTranslations},
                            {pis.node(g.pis_hi), kTransverse},
                            {pis.node(l.piston_lug), kAll},
                            {pis.node(l.piston_bottom), kAll}},
                           nm, z, beta, &m.modes[PISTON]);
  m.model[UPPER_LINK] =
      reduce(g.upper, {{g.u0, kHinge}, {g.u1, kHinge}}, nm, z, beta, &m.modes[UPPER_LINK]);
  m.model[LOWER_LINK] =
      reduce(g.lower, {{g.w1, kHinge}, {g.w0, kTranslations}}, nm, z, beta, &m.modes[LOWER_LINK]);
  // Attachments off the axis (the link hinges) move rigidly with the nearest node: the lug's.
  const NodalShapes &cs = m.model[CYLINDER]->shapes, &ps = m.model[PISTON]->shapes;
  if (cs.nearest(m.at(CYLINDER, l.upper_hinge)) != cyl.node(z_lug_c) ||
      ps.nearest(m.at(PISTON, l.lower_hinge)) != pis.node(l.piston_lug) ||
      ps.nearest(m.at(PISTON, Vec3(0, 0, l.piston_bottom))) != pis.node(l.piston_bottom))
    throw std::logic_error("a link hinge is not attached to its lug node");
  m.cylinder_curve = cyl.ascending;
  m.piston_curve = pis.ascending;
  return m;
}

void NoseGearSystem::add_bodies(const Members& m) {
  const Structure& s = s_;
  auto add_rigid = [&](int id, double mass, const Mat3& J) {
    Body b;
    b.name = kBodyNames[id];
    b.mass = mass;
    b.inertia = J;
    sys_.add_body(b);
  };
  for (int id = 0; id < n_body_ids; ++id) {
    if (m.model[id]) {
      sys_.add_body(make_flexible_body(kBodyNames[id], m.model[id]));
      frame_origin_[id] = m.model[id]->origin;
      continue;
    }
    frame_origin_[id] = Vec3::Zero();
    if (id == AIRFRAME) add_rigid(id, s.airframe_mass, Vec3(10, 10, 10).asDiagonal());
    if (id == AXLE) add_rigid(id, s.axle_mass, s.axle_inertia * Mat3::Identity());
    if (id == WHEEL)
      add_rigid(id, s.wheel_mass,
                Vec3(s.wheel_diametral_inertia, s.wheel_spin_inertia, s.wheel_diametral_inertia)
                    .asDiagonal());
    if (id == RUNWAY) add_rigid(id, 1000.0, 100.0 * Mat3::Identity());
  }
}

// Bodies in the strut are oriented like the strut frame (rotated by the rake), so their joint
// frames have identity axes; the airframe is level, its housing frame is rotated.
void NoseGearSystem::add_joints(const Members& m) {
  const Layout& l = m.l;
  auto fc = [&](const Vec3& x) { return m.at(CYLINDER, x); };
  auto fp = [&](const Vec3& x) { return m.at(PISTON, x); };
  auto fu = [&](const Vec3& x) { return m.at(UPPER_LINK, x); };
  auto fl = [&](const Vec3& x) { return m.at(LOWER_LINK, x); };
  const Vec3 cyl_top(0, 0, 0), cyl_bottom(0, 0, -s_.cylinder_length), pis_top(0, 0, l.piston_top),
      pis_bottom(0, 0, l.piston_bottom);
  const Mat3 R = rake_rotation(s_.rake);
  sys_.add_constraint(std::make_unique<TranslationalJoint>(
      "airframe slider", ground, axes(Vec3::Zero()), AIRFRAME, axes(Vec3::Zero())));
  sys_.add_constraint(std::make_unique<RevoluteJoint>("housing", AIRFRAME, axes(Vec3::Zero(), R),
                                                      CYLINDER, axes(fc(cyl_top))));
  sys_.add_constraint(std::make_unique<PointOnCurve>("lower bearing", CYLINDER, fc(cyl_bottom),
                                                     PISTON, axes(fp(pis_top)), m.piston_curve));
  sys_.add_constraint(std::make_unique<PointOnCurve>("upper bearing", PISTON, fp(pis_top), CYLINDER,
                                                     axes(fc(cyl_top)), m.cylinder_curve));
  sys_.add_constraint(std::make_unique<RevoluteJoint>("upper link hinge", CYLINDER,
                                                      hinge_y(fc(l.upper_hinge)), UPPER_LINK,
                                                      hinge_y(fu(l.upper_hinge))));
  sys_.add_constraint(std::make_unique<RevoluteJoint>("apex hinge", UPPER_LINK, hinge_y(fu(l.apex)),
                                                      LOWER_LINK, hinge_y(fl(l.apex))));
  sys_.add_constraint(std::make_unique<SphericalJoint>(
      "lower link joint", LOWER_LINK, fl(l.lower_hinge), PISTON, fp(l.lower_hinge)));
  sys_.add_constraint(std::make_unique<FixedJoint>("axle", PISTON, axes(fp(pis_bottom)), AXLE,
                                                   axes(pis_bottom - l.axle)));
  sys_.add_constraint(std::make_unique<FixedJoint>("wheel hub", AXLE, axes(l.wheel - l.axle), WHEEL,
                                                   axes(Vec3::Zero())));
  Mat3 along_x;
  along_x.col(0) = Vec3(0, 1, 0);
  along_x.col(1) = Vec3(0, 0, 1);
  along_x.col(2) = Vec3(1, 0, 0);
  sys_.add_constraint(std::make_unique<TranslationalJoint>(
      "runway guide", ground, axes(Vec3::Zero(), along_x), RUNWAY, axes(Vec3::Zero(), along_x)));
  runway_drive_ = &sys_.add_constraint(std::make_unique<Driver>(
      "runway drive",
      std::make_unique<AxialCoordinate>("runway x", ground, axes(Vec3::Zero(), along_x), RUNWAY,
                                        Vec3::Zero()),
      Motion{}));
}

std::unique_ptr<Coordinate> NoseGearSystem::steering_angle(const Members& m,
                                                           const char* name) const {
  return node_rotation(name, AIRFRAME, rake_rotation(s_.rake), Vec3::Zero(), CYLINDER,
                       m.at(CYLINDER, Vec3(0, 0, 0)));
}

std::unique_ptr<Coordinate> NoseGearSystem::stroke_coordinate(const Members& m,
                                                              const char* name) const {
  return std::make_unique<AxialCoordinate>(name, CYLINDER, axes(m.at(CYLINDER, Vec3(0, 0, 0))),
                                           PISTON, m.at(PISTON, Vec3(0, 0, m.l.piston_top)),
                                           s_.cylinder_length - s_.bearing_spacing);
}

// The three rigid ones, then every modal coordinate.
void NoseGearSystem::add_independent_coordinates(const Members& m) {
  sys_.add_independent(std::make_unique<AxialCoordinate>("airframe_z", ground, axes(Vec3::Zero()),
                                                         AIRFRAME, Vec3::Zero()));
  sys_.add_independent(steering_angle(m, "steering_angle"));
  sys_.add_independent(stroke_coordinate(m, "stroke"));
  for (int id : {CYLINDER, PISTON, UPPER_LINK, LOWER_LINK}) {
    const FlexibleModel& f = *m.model[id];
    for (int k = 0; k < f.n_modes(); ++k) {
      const std::string name = std::string(kBodyNames[id]) + ".eta[" + std::to_string(k + 1) + "]";
      sys_.add_independent(std::make_unique<GeneralizedCoordinate>(name, sys_.offset(id) + 7 + k));
      // A node's rotation counts at 0.1 m (a tube's torsion moves no node on its axis).
      double reach = 0.0;
      for (std::size_t n = 0; n < f.shapes.Phi.size(); ++n)
        reach =
            std::max({reach, f.shapes.Phi[n].col(k).norm(), 0.1 * f.shapes.Psi[n].col(k).norm()});
      modal_.push_back({id, k, std::sqrt(m.modes[id].omega2(k)), 1e-3 / reach});
    }
  }
}

void NoseGearSystem::add_measures(const Members& m) {
  const Mat3 R = rake_rotation(s_.rake);
  const Vec3 cyl_top = m.at(CYLINDER, Vec3(0, 0, 0)),
             pis_bottom = m.at(PISTON, Vec3(0, 0, m.l.piston_bottom));
  torsion_ = node_rotation("torsion", CYLINDER, Mat3::Identity(), cyl_top, PISTON, pis_bottom);
  bending_lateral_ =
      std::make_unique<NodeAngle>("lateral bending", AIRFRAME, Vec3(-R.col(1)), Vec3(R.col(2)),
                                  Vec3::Zero(), PISTON, Vec3::UnitZ(), Vec3::UnitZ(), pis_bottom);
  bending_fore_aft_ =
      std::make_unique<NodeAngle>("fore-aft bending", AIRFRAME, Vec3(R.col(0)), Vec3(R.col(2)),
                                  Vec3::Zero(), PISTON, Vec3::UnitZ(), Vec3::UnitZ(), pis_bottom);
}

void NoseGearSystem::add_forces(const Members& m) {
  sys_.add_force(std::make_unique<Gravity>(sys_, Vec3(0, 0, -s_.g)));
  load_ =
      &sys_.add_force(std::make_unique<AppliedForce>("load", AIRFRAME, Vec3::Zero(), Vec3::Zero()));
  damper_ = &sys_.add_force(std::make_unique<CoordinateForce>(
      "shimmy damper", steering_angle(m, "steering"), std::make_unique<ShimmyDamperLaw>()));
  shock_ = &sys_.add_force(std::make_unique<CoordinateForce>(
      "shock absorber", stroke_coordinate(m, "stroke"), std::make_unique<GasSpringLaw>()));
  rotor_ = &sys_.add_force(
      std::make_unique<SpinningRotor>("wheel spin", WHEEL, Vec3(0, 1, 0), s_.wheel_spin_inertia));
  tire_ = &sys_.add_force(
      std::make_unique<Tire>("tire", WHEEL, Vec3(0, 1, 0), RUNWAY, TireParameters{}));
}

void NoseGearSystem::assemble_guess(double stroke) {
  const Layout l = layout(s_, stroke), l0 = layout(s_, 0.0);
  const Mat3 R = rake_rotation(s_.rake);
  const Vec3 top(0, 0, static_height(s_, Forces{}, stroke));
  // The links turn about their hinges from the drawn (full extension) layout to this stroke.
  const Mat3 turn_upper =
      Eigen::Quaterniond::FromTwoVectors(l0.apex - l0.upper_hinge, l.apex - l.upper_hinge)
          .toRotationMatrix();
  const Mat3 turn_lower =
      Eigen::Quaterniond::FromTwoVectors(l0.apex - l0.lower_hinge, l.apex - l.lower_hinge)
          .toRotationMatrix();
  const Vec3 up(0, 0, stroke);
  const Vec3 pos[n_body_ids] = {
      Vec3::Zero(),
      frame_origin_[CYLINDER],
      frame_origin_[PISTON] + up,
      l.upper_hinge + turn_upper * (frame_origin_[UPPER_LINK] - l0.upper_hinge),
      l.lower_hinge + turn_lower * (frame_origin_[LOWER_LINK] - l0.lower_hinge),
      l.axle,
      l.wheel,
      Vec3::Zero()};
  for (int b = 0; b < n_body_ids; ++b) {
    Body& body = sys_.body(b);
    body.r0 = b == AIRFRAME ? top : b == RUNWAY ? Vec3::Zero() : Vec3(top + R * pos[b]);
    body.A0 = b == AIRFRAME || b == RUNWAY ? Mat3::Identity()
              : b == UPPER_LINK            ? Mat3(R * turn_upper)
              : b == LOWER_LINK            ? Mat3(R * turn_lower)
                                           : R;
  }
  sys_.assemble_initial_guess();
}

SolveReport NoseGearSystem::evaluate(const Forces& f, const double* x, const double* xd,
                                     double Fy_state, double Mz_state, double* xdd, double* dFy,
                                     double* dMz) {
  runway_drive_->motion = Motion{0.0, -f.V, 0.0};
  load_->F = Vec3(0, 0, -f.Fz);
  auto& d = static_cast<ShimmyDamperLaw&>(damper_->law());
  d.scale = f.damper_scale;
  d.c1 = f.c1;
  d.c2 = f.c2;
  d.w0 = f.w0;
  auto& g = static_cast<GasSpringLaw&>(shock_->law());
  g.p0 = f.gas_p0;
  g.V0 = f.gas_V0;
  g.area = f.gas_area;
  g.n = f.gas_n;
  g.c = f.sa_damping;
  rotor_->Omega = f.V / s_.wheel_radius;
  tire_->par = TireParameters{
      s_.wheel_radius, f.tire_kz, f.tire_cz, f.Cfa, f.sigma, f.rp, f.mu, 1e-2, f.tire_Fz_peak};
  tire_->Fy_state = Fy_state;
  tire_->Mz_state = Mz_state;

  const int n = n_coords();
  const Eigen::Map<const Eigen::VectorXd> X(x, n), XD(xd, n);
  Eigen::VectorXd XDD;
  SolveReport rep = sys_.solve(0.0, X, XD, XDD);  // autonomous: the runway's position is irrelevant
  if (!rep.ok) {  // warm start lost (a large jump of the states): once more from the nominal layout
    const SolveReport first = rep;
    assemble_guess(x[stroke]);
    rep = sys_.solve(0.0, X, XD, XDD);
    if (!rep.ok) rep.message = first.message + "; from the nominal layout: " + rep.message;
  }
  if (!rep.ok) return rep;
  for (int i = 0; i < n; ++i) xdd[i] = XDD(i);
  *dFy = tire_->dFy;
  *dMz = tire_->dMz;
  return rep;
}

bool NoseGearSystem::jacobian(Eigen::MatrixXd& J, std::string& why) {
  const int n = n_coords(), m = 2 * n + 4;
  // Columns: x (0..n-1), xd (n..2n-1), Fy_state (2n), Mz_state (2n+1), V (2n+2), Fz (2n+3).
  // Passes of at most kLanes lanes; the directions that move q (x, and V through the runway
  // driver) first, so that the fewest passes pay the constraint rows in Dual (mbs/README.md).
  std::vector<int> order;
  order.reserve(m);
  for (int i = 0; i < n; ++i) order.push_back(i);
  order.push_back(2 * n + 2);
  for (int i = 0; i < n; ++i) order.push_back(n + i);
  order.insert(order.end(), {2 * n, 2 * n + 1, 2 * n + 3});
  auto clear_seeds = [&] {  // (evaluate() also clears them: it assigns every parameter a number)
    tire_->Fy_state.d.setZero();
    tire_->Mz_state.d.setZero();
    runway_drive_->motion.f1.d.setZero();
    rotor_->Omega.d.setZero();
    load_->F.d.setZero();
  };
  // Rows: der(x), der(xd), der(Fy_state), der(Mz_state), measures.
  J.setZero(2 * n + 2 + n_measures, m);
  for (int i = 0; i < n; ++i) J(i, n + i) = 1.0;  // der(x) = xd
  Eigen::MatrixXd dx, dxd, dxdd;
  for (int start = 0; start < m; start += kLanes) {
    const int L = std::min(kLanes, m - start);
    dx.setZero(n, L);
    dxd.setZero(n, L);
    for (int l = 0; l < L; ++l) {
      const int c = order[start + l];
      if (c < n) {
        dx(c, l) = 1.0;
      } else if (c < 2 * n) {
        dxd(c - n, l) = 1.0;
      } else if (c == 2 * n) {
        tire_->Fy_state.d(l) = 1.0;
      } else if (c == 2 * n + 1) {
        tire_->Mz_state.d(l) = 1.0;
      } else if (c == 2 * n + 2) {
        // V: the runway moves at -V (motion f1), the wheel spins at V / R.
        runway_drive_->motion.f1.d(l) = -1.0;
        rotor_->Omega.d(l) = 1.0 / s_.wheel_radius;
      } else {  // Fz: the load is (0, 0, -Fz)
        load_->F.d(2, l) = -1.0;
      }
    }
    const SolveReport r = sys_.solve_tangents(dx, dxd, dxdd);
    clear_seeds();
    if (!r.ok) return why = r.message, false;
    Eigen::Matrix<double, n_measures, kLanes> dm;
    for (int k = 0; k < n_measures; ++k)
      dm.row(k) = measure_tangent(static_cast<Measure>(k)).transpose();
    for (int l = 0; l < L; ++l) {
      const int c = order[start + l];
      J.block(n, c, n, 1) = dxdd.col(l);
      J(2 * n, c) = tire_->tangent.dFy.derivatives()(l);
      J(2 * n + 1, c) = tire_->tangent.dMz.derivatives()(l);
      J.block<n_measures, 1>(2 * n + 2, c) = dm.col(l);
    }
  }
  if (!J.allFinite()) return why = "non-finite tangents", false;
  return true;
}

double NoseGearSystem::measure(Measure m) {
  switch (m) {
    case TORSION: return torsion_->evaluate(sys_.update_kinematics()).v;
    case BENDING_LATERAL: return bending_lateral_->evaluate(sys_.update_kinematics()).v;
    case BENDING_FORE_AFT: return bending_fore_aft_->evaluate(sys_.update_kinematics()).v;
    case TIRE_FY: return tire_->Fy;
    case TIRE_MZ: return tire_->Mz;
    case TIRE_FZ: return tire_->Fz;
    case TIRE_CFA: return tire_->Cfa;
    case TIRE_SIGMA: return tire_->sigma;
    case SHOCK_FORCE: return shock_->force;
    case n_measures: break;
  }
  return std::nan("");
}

Lanes NoseGearSystem::measure_tangent(Measure m) const {
  const KinematicsT<Dual>& k = sys_.tangent_kinematics();
  switch (m) {
    case TORSION: return torsion_->evaluate(k).v.derivatives();
    case BENDING_LATERAL: return bending_lateral_->evaluate(k).v.derivatives();
    case BENDING_FORE_AFT: return bending_fore_aft_->evaluate(k).v.derivatives();
    case TIRE_FY: return tire_->tangent.Fy.derivatives();
    case TIRE_MZ: return tire_->tangent.Mz.derivatives();
    case TIRE_FZ: return tire_->tangent.Fz.derivatives();
    case TIRE_CFA: return tire_->tangent.Cfa.derivatives();
    case TIRE_SIGMA: return tire_->tangent.sigma.derivatives();
    case SHOCK_FORCE: return shock_->force_tangent.derivatives();
    case n_measures: break;
  }
  return Lanes::Constant(std::nan(""));
}

bool NoseGearSystem::static_equilibrium(const Forces& f, std::vector<double>& x, int held) {
  const int n = n_coords();
  if (x.empty()) {
    const double s0 = static_stroke(s_, f);
    x.assign(n, 0.0);
    x[airframe_z] = static_height(s_, f, s0);
    x[stroke] = s0;
    assemble_guess(s0);
  }
  std::vector<int> free;
  for (int i = 0; i < n; ++i)
    if (i != held) free.push_back(i);
  const int m = static_cast<int>(free.size());
  const std::vector<double> zero(n, 0.0);
  std::vector<double> a(n), ap(n), am(n), xp;
  double dFy, dMz;
  auto accel = [&](const std::vector<double>& y, std::vector<double>& out) {
    return evaluate(f, y.data(), zero.data(), 0.0, 0.0, out.data(), &dFy, &dMz).ok;
  };
  for (int it = 0; it < 12; ++it) {
    if (!accel(x, a)) return false;
    double worst = 0.0;
    Eigen::VectorXd r(m);
    for (int i = 0; i < m; ++i) {
      r(i) = a[free[i]];
      worst = std::max(worst, std::fabs(r(i)));
    }
    if (worst < 1e-9) return true;
    Eigen::MatrixXd J(m, m);
    for (int jj = 0; jj < m; ++jj) {
      const int j = free[jj];
      const double h = j < n_rigid_coords ? 1e-7 : 1e-4 * modal_[j - n_rigid_coords].nominal;
      xp = x;
      xp[j] += h;
      if (!accel(xp, ap)) return false;
      xp[j] -= 2 * h;
      if (!accel(xp, am)) return false;
      for (int i = 0; i < m; ++i) J(i, jj) = (ap[free[i]] - am[free[i]]) / (2 * h);
    }
    const Eigen::VectorXd dx = J.partialPivLu().solve(-r);
    for (int i = 0; i < m; ++i) x[free[i]] += dx(i);
  }
  return false;
}

}  // namespace fmubif::gear
