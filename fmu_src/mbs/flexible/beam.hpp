// A lumped-mass finite-element mesh of 3D beam (frame) elements: 6 degrees of freedom per node
// (ux, uy, uz, thx, thy, thz, global axes), two-node Euler-Bernoulli or Timoshenko elements
// with tube or rectangular sections. The mesh knows nothing of the multibody system; a flexible
// body is made from its stiffness and mass matrices (see craig_bampton.hpp, flexible_body.hpp).
#pragma once

#include <vector>

#include <Eigen/Dense>

#include "mbs/expr.hpp"

namespace fmubif::mbs {

struct Material {
  double E = 0.0;    // Young's modulus, Pa
  double G = 0.0;    // shear modulus, Pa
  double rho = 0.0;  // density, kg/m^3
  static Material isotropic(double E, double nu, double rho) {
    return {E, E / (2.0 * (1.0 + nu)), rho};
  }
};

// Section properties in the element's local axes (x along the element, y and z across).
struct Section {
  double A = 0.0;      // area
  double Iy = 0.0;     // second moment about local y (bending with deflection along z)
  double Iz = 0.0;     // second moment about local z (deflection along y)
  double J = 0.0;      // Saint-Venant torsion constant
  double Ip = 0.0;     // polar second moment Iy + Iz (rotary inertia in torsion)
  double kappa = 0.0;  // Timoshenko shear coefficient
  // Circular tube, outer and inner radius (ri = 0: solid); Cowper's shear coefficient.
  static Section tube(double ro, double ri, double nu = 0.3);
  // Rectangle, width b along local y and height h along local z; J from Saint-Venant's series.
  static Section rectangle(double b, double h, double nu = 0.3);
};

struct BeamElement {
  int i = 0, j = 0;  // node indices
  Section section;
  Material material;
  Vec3 up = Vec3::UnitZ();  // local z leans towards it (see BeamMesh::add_element)
};

class BeamMesh {
 public:
  bool timoshenko = false;  // shear deformation in the element stiffness

  int add_node(const Vec3& x);
  // An element from node i to node j; `up` fixes the local axes: y = up cross x, z = x cross y
  // (local z leans towards `up`); `up` must not be parallel to the element.
  int add_element(int i, int j, const Section& s, const Material& m,
                  const Vec3& up = Vec3::UnitZ());
  // n equal elements on a straight line from node i to a new end node at x; returns the end node.
  int add_line(int i, const Vec3& x, int n, const Section& s, const Material& m,
               const Vec3& up = Vec3::UnitZ());
  // A concentrated mass with rotary inertia (global axes) at a node (a collar, a fitting).
  void add_point_mass(int node, double m, const Mat3& J = Mat3::Zero());

  int n_nodes() const { return static_cast<int>(nodes_.size()); }
  int n_dof() const { return 6 * n_nodes(); }
  const Vec3& node(int n) const { return nodes_[n]; }
  const std::vector<BeamElement>& elements() const { return elements_; }

  // Rows: local x, y, z of element e in global components.
  Mat3 local_axes(int e) const;
  // The element's 12 x 12 stiffness in local axes.
  Eigen::Matrix<double, 12, 12> local_stiffness(int e) const;

  // Assembled stiffness (6N x 6N) and lumped mass: per node m I for the translations and a 3x3
  // rotary inertia block (each element gives each end node half its mass, and the rotary inertia
  // of its half, section rotary inertia rho I L/2 plus (m/2) (L/2)^2/3 across the axis).
  Eigen::MatrixXd stiffness() const;
  Eigen::MatrixXd mass() const;
  double total_mass() const;

 private:
  std::vector<Vec3> nodes_;
  std::vector<BeamElement> elements_;
  std::vector<double> point_m_;
  std::vector<Mat3> point_J_;
};

// Dofs 6n .. 6n+5 of each listed node.
std::vector<int> node_dofs(const std::vector<int>& nodes);
// All dofs 0 .. n-1 not in `removed`, in increasing order.
std::vector<int> complement(int n, const std::vector<int>& removed);
// M(rows, cols).
Eigen::MatrixXd submatrix(const Eigen::MatrixXd& M, const std::vector<int>& rows,
                          const std::vector<int>& cols);

}  // namespace fmubif::mbs
