#include "mbs/flexible/beam.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace fmubif::mbs {

Section Section::tube(double ro, double ri, double nu) {
  if (!(ro > ri && ri >= 0.0)) throw std::invalid_argument("tube: need ro > ri >= 0");
  Section s;
  s.A = M_PI * (ro * ro - ri * ri);
  s.Iy = s.Iz = M_PI * (std::pow(ro, 4) - std::pow(ri, 4)) / 4.0;
  s.Ip = s.J = s.Iy + s.Iz;  // a circular section does not warp
  const double m2 = (ri / ro) * (ri / ro), a = (1.0 + m2) * (1.0 + m2);
  s.kappa = 6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m2);
  return s;
}

Section Section::rectangle(double b, double h, double nu) {
  if (!(b > 0.0 && h > 0.0)) throw std::invalid_argument("rectangle: need b, h > 0");
  Section s;
  s.A = b * h;
  s.Iy = b * h * h * h / 12.0;
  s.Iz = h * b * b * b / 12.0;
  s.Ip = s.Iy + s.Iz;
  const double a = std::max(b, h), c = std::min(b, h);
  double sum = 0.0;  // Saint-Venant: sum over odd n of tanh(n pi a / 2c) / n^5 (converges fast)
  for (int n = 1; n < 40; n += 2) sum += std::tanh(n * M_PI * a / (2.0 * c)) / std::pow(n, 5);
  s.J = a * c * c * c / 3.0 * (1.0 - 192.0 / std::pow(M_PI, 5) * (c / a) * sum);
  s.kappa = 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu);
  return s;
}

int BeamMesh::add_node(const Vec3& x) {
  nodes_.push_back(x);
  return n_nodes() - 1;
}

int BeamMesh::add_element(int i, int j, const Section& s, const Material& m, const Vec3& up) {
  if (i < 0 || j < 0 || i >= n_nodes() || j >= n_nodes() || i == j)
    throw std::invalid_argument("beam element: bad nodes");
  const Vec3 d = nodes_[j] - nodes_[i];
  if (d.norm() == 0.0 || d.cross(up).norm() <= 1e-9 * d.norm() * up.norm())
    throw std::invalid_argument("beam element: zero length or `up` parallel to the element");
  elements_.push_back({i, j, s, m, up});
  return static_cast<int>(elements_.size()) - 1;
}

int BeamMesh::add_line(int i, const Vec3& x, int n, const Section& s, const Material& m,
                       const Vec3& up) {
  const Vec3 x0 = nodes_.at(i);
  int prev = i;
  for (int k = 1; k <= n; ++k) {
    const int next = add_node(x0 + (x - x0) * (static_cast<double>(k) / n));
    add_element(prev, next, s, m, up);
    prev = next;
  }
  return prev;
}

void BeamMesh::add_point_mass(int node, double m, const Mat3& J) {
  point_m_.resize(n_nodes(), 0.0);
  point_J_.resize(n_nodes(), Mat3::Zero());
  point_m_.at(node) += m;
  point_J_.at(node) += J;
}

Mat3 BeamMesh::local_axes(int e) const {
  const BeamElement& el = elements_[e];
  const Vec3 x = (nodes_[el.j] - nodes_[el.i]).normalized();
  const Vec3 y = el.up.cross(x).normalized();
  Mat3 R;
  R.row(0) = x.transpose();
  R.row(1) = y.transpose();
  R.row(2) = x.cross(y).transpose();
  return R;
}

Eigen::Matrix<double, 12, 12> BeamMesh::local_stiffness(int e) const {
  const BeamElement& el = elements_[e];
  const Section& s = el.section;
  const double L = (nodes_[el.j] - nodes_[el.i]).norm(), E = el.material.E, G = el.material.G;
  Eigen::Matrix<double, 12, 12> k = Eigen::Matrix<double, 12, 12>::Zero();
  auto pair = [&](int a, int b, double v) {  // symmetric entry
    k(a, b) += v;
    if (a != b) k(b, a) += v;
  };
  const double ka = E * s.A / L, kt = G * s.J / L;
  pair(0, 0, ka), pair(6, 6, ka), pair(0, 6, -ka);
  pair(3, 3, kt), pair(9, 9, kt), pair(3, 9, -kt);
  // Bending with deflection along y (v, thz: dofs 1, 5, 7, 11) and along z (w, thy: 2, 4, 8, 10);
  // phi = 12 E I / (kappa G A L^2) is the Timoshenko shear flexibility (0 for Euler-Bernoulli).
  auto bending = [&](int v1, int t1, int v2, int t2, double I, double sign) {
    const double phi = timoshenko ? 12.0 * E * I / (s.kappa * G * s.A * L * L) : 0.0;
    const double c = E * I / (L * L * L * (1.0 + phi));
    pair(v1, v1, 12 * c), pair(v2, v2, 12 * c), pair(v1, v2, -12 * c);
    pair(v1, t1, sign * 6 * L * c), pair(v1, t2, sign * 6 * L * c);
    pair(v2, t1, -sign * 6 * L * c), pair(v2, t2, -sign * 6 * L * c);
    pair(t1, t1, (4 + phi) * L * L * c), pair(t2, t2, (4 + phi) * L * L * c),
        pair(t1, t2, (2 - phi) * L * L * c);
  };
  bending(1, 5, 7, 11, s.Iz, +1.0);  // thz = dv/dx
  bending(2, 4, 8, 10, s.Iy, -1.0);  // thy = -dw/dx
  return k;
}

Eigen::MatrixXd BeamMesh::stiffness() const {
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n_dof(), n_dof());
  for (int e = 0; e < static_cast<int>(elements_.size()); ++e) {
    const Mat3 R = local_axes(e);
    Eigen::Matrix<double, 12, 12> T = Eigen::Matrix<double, 12, 12>::Zero();
    for (int b = 0; b < 4; ++b) T.block<3, 3>(3 * b, 3 * b) = R;
    const Eigen::Matrix<double, 12, 12> kg = T.transpose() * local_stiffness(e) * T;
    const int n[2] = {elements_[e].i, elements_[e].j};
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b) K.block<6, 6>(6 * n[a], 6 * n[b]) += kg.block<6, 6>(6 * a, 6 * b);
  }
  return K;
}

Eigen::MatrixXd BeamMesh::mass() const {
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n_dof(), n_dof());
  for (int e = 0; e < static_cast<int>(elements_.size()); ++e) {
    const BeamElement& el = elements_[e];
    const Section& s = el.section;
    const double rho = el.material.rho, L = (nodes_[el.j] - nodes_[el.i]).norm(),
                 mh = 0.5 * rho * s.A * L;
    const Vec3 Jl(0.5 * rho * s.Ip * L, 0.5 * rho * s.Iy * L + mh * L * L / 12.0,
                  0.5 * rho * s.Iz * L + mh * L * L / 12.0);
    const Mat3 R = local_axes(e), Jg = R.transpose() * Jl.asDiagonal() * R;
    for (int n : {el.i, el.j}) {
      M.block<3, 3>(6 * n, 6 * n) += mh * Mat3::Identity();
      M.block<3, 3>(6 * n + 3, 6 * n + 3) += Jg;
    }
  }
  for (int n = 0; n < static_cast<int>(point_m_.size()); ++n) {
    M.block<3, 3>(6 * n, 6 * n) += point_m_[n] * Mat3::Identity();
    M.block<3, 3>(6 * n + 3, 6 * n + 3) += point_J_[n];
  }
  return M;
}

double BeamMesh::total_mass() const {
  const Eigen::MatrixXd M = mass();
  double m = 0.0;
  for (int n = 0; n < n_nodes(); ++n) m += M(6 * n, 6 * n);
  return m;
}

std::vector<int> node_dofs(const std::vector<int>& nodes) {
  std::vector<int> d;
  for (int n : nodes)
    for (int k = 0; k < 6; ++k) d.push_back(6 * n + k);
  return d;
}

std::vector<int> complement(int n, const std::vector<int>& removed) {
  std::vector<bool> out(n, false);
  for (int r : removed) out.at(r) = true;
  std::vector<int> keep;
  for (int i = 0; i < n; ++i)
    if (!out[i]) keep.push_back(i);
  return keep;
}

Eigen::MatrixXd submatrix(const Eigen::MatrixXd& M, const std::vector<int>& rows,
                          const std::vector<int>& cols) {
  Eigen::MatrixXd S(rows.size(), cols.size());
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t j = 0; j < cols.size(); ++j) S(i, j) = M(rows[i], cols[j]);
  return S;
}

}  // namespace fmubif::mbs
