// Craig-Bampton reduction of a free finite-element body, and the deformation modes a floating
// frame of reference needs.
//
// Boundary (interface) dofs b are the dofs of the joint attachment nodes; the interior i are the
// rest. The Craig-Bampton basis T = [[I, 0], [-K_ii^-1 K_ib, Phi_ik]] holds the static constraint
// modes (unit displacement of one boundary dof, the others held, the interior in static
// equilibrium) and k fixed-interface normal modes (the lowest eigenmodes with the boundary held).
// It is a Rayleigh-Ritz basis, so its eigenfrequencies bound the full ones from above and fall
// towards them as k grows (the spaces are nested).
//
// The constraint modes reproduce every rigid motion of the body exactly, while the floating
// frame already carries them; deformation_modes() solves the reduced eigenproblem and drops its
// six zero-frequency (rigid) modes, which leaves mass-normalised modes M-orthogonal to the rigid
// motions (the body's centre of mass and, to first order, its orientation do not move with them)
// with diagonal modal stiffness omega^2.
#pragma once

#include <vector>

#include <Eigen/Dense>

namespace fmubif::mbs {

struct CraigBampton {
  Eigen::MatrixXd T;     // n_dof x (n_boundary + n_normal)
  Eigen::MatrixXd K, M;  // T^T K T, T^T M T
  int n_boundary = 0, n_normal = 0;
};

// K, M of the free body (n_dof x n_dof, M positive definite); boundary: the interface dofs (they
// must hold the body statically: K_ii positive definite); normal_modes: k >= 0.
CraigBampton craig_bampton(const Eigen::MatrixXd& K, const Eigen::MatrixXd& M,
                           const std::vector<int>& boundary, int normal_modes);

struct DeformationModes {
  Eigen::MatrixXd Phi;           // n_dof x n_eta, mass-normalised (Phi^T M Phi = I)
  Eigen::VectorXd omega2;        // Phi^T K Phi = diag(omega2), ascending
  Eigen::VectorXd rigid_omega2;  // the six dropped eigenvalues (zero up to rounding)
};

// The Craig-Bampton basis without the six rigid-body modes of the free body.
DeformationModes deformation_modes(const CraigBampton& cb);

// Eigenfrequencies (rad/s, ascending) of the reduced model (cb.K, cb.M).
Eigen::VectorXd reduced_frequencies(const CraigBampton& cb);

}  // namespace fmubif::mbs
