// A flexible body in the floating frame of reference: q = [r, p, eta] with eta the coordinates of
// the deformation modes (craig_bampton.hpp). The frame origin is the undeformed centre of mass
// of the mesh, its axes the mesh's axes; node n of the mesh sits at s_n + Phi_n eta in the frame.
//
// Kinetic energy, summed over the lumped node masses at their deformed positions:
//   T = sum_n 1/2 m_n |v_n|^2 + 1/2 w_n^T J_n w_n,   v_n = rd + d/dt (A (s_n + Phi_n eta)),
//   w_n = omega' + Psi_n etad (body axes),
// so the mass matrix and the quadratic-velocity forces follow exactly from the node sums
// (System::mass_matrix, quadratic_velocity_forces). The node rotary inertias J_n are included,
// with the node's elastic rotation linearised and J_n kept in the frame's axes (their elastic
// rotation is second order); the linearised model is then exactly the reduced FE model
// (Phi^T M_FE Phi = I). Internal forces: -K eta - D etad (modal stiffness and damping).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "mbs/expr.hpp"
#include "mbs/system.hpp"

namespace fmubif::mbs {

class BeamMesh;
struct DeformationModes;

struct FlexibleModel {
  NodalShapes shapes;          // nodes and mode shapes in the floating frame
  std::vector<double> m;       // node masses
  std::vector<Mat3> J;         // node rotary inertias (frame axes)
  Eigen::MatrixXd K, D;        // modal stiffness and damping (n_eta x n_eta)
  Vec3 origin = Vec3::Zero();  // the frame origin in mesh coordinates (the centre of mass)
  int n_modes() const { return static_cast<int>(K.rows()); }
  // Position in the floating frame of a point given in mesh coordinates (for joint attachments).
  Vec3 frame_point(const Vec3& x) const { return x - origin; }
};

// From a mesh and its deformation modes; damping_ratio zeta gives D = diag(2 zeta omega_i).
std::shared_ptr<const FlexibleModel> make_flexible_model(const BeamMesh& mesh,
                                                         const DeformationModes& modes,
                                                         double damping_ratio);

// A Body carrying the model, with its undeformed total mass and inertia about the frame origin
// (what Gravity and reports read); place it with r0, A0 as a rigid body.
Body make_flexible_body(std::string name, std::shared_ptr<const FlexibleModel> model);

}  // namespace fmubif::mbs
