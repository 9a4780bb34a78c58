// The laparoscope's frames from the arm's pose: {b} the connector, {e} the shaft's end L_rod along z of
// {b}, {c} the camera ({e} for a rigid scope; the tip of the bending section for a flexible one).
// Twists are [omega; v] (the paper's order) in body frames; SI units.
#pragma once

#include "rcmbench/arm.hpp"
#include "rcmbench/types.hpp"

namespace rcmbench {

struct ScopeState {
  Mat3 R;      // sR_b = sR_e (the shaft's orientation)
  Vec3 p_b;    // connector [m]
  Vec3 p_e;    // shaft end, p_b + L_rod z_b [m]
  Vec3 p_c;    // camera [m]
  Mat3 R_c;    // sR_c
  Mat bJ;      // body Jacobian of {b}, 6 x nq
  Mat eJ;      // body Jacobian of {e}, 6 x nq: Ad_eb bJ
  Mat cJ;      // body Jacobian of {c}, 6 x (nq + nb)
  double L_rod = 0.0;  // [m]
};

// The constant-curvature bending section of length L between {e} and {c}: bending angles
// theta = (theta_x, theta_y) [rad] are the rotation vector (theta_x, theta_y, 0) of {c} in {e};
// ep_c = L (1 - cos phi)/phi^2 (theta_y, -theta_x, 0) + L (sin phi / phi) z, phi = |theta|.
struct BendPose {
  Mat4 T_ec;             // pose of {c} in {e}
  Eigen::Matrix<double, 6, 2, Eigen::RowMajor> J;  // body twist of {c} per unit theta_dot
};
BendPose bending_pose(double L_bend, double theta_x, double theta_y);

// R, p_b, p_e = p_b + L_rod z_b, bJ (pinocchio's [v; omega] rows reordered), eJ = Ad_eb bJ with
// Ad_eb = [[I, 0], [-[p]x, I]], p = (0, 0, L_rod); the camera is {e}
void rigid_scope(const ArmPose& pose, double L_rod, ScopeState& out);

// the camera at the bending section's tip: R_c = R eR_c, p_c = p_e + R ep_c,
// cJ = [Ad(T_ec^-1) eJ, J_bend] with Ad(T^-1) = [[R', 0], [-R'[p]x, R']]
void bent_camera(const BendPose& bend, ScopeState& st);

}  // namespace rcmbench
