#include "rcmbench/scope.hpp"

#include <cmath>
#include <pinocchio/spatial.hpp>

namespace rcmbench {

static constexpr int PAPER_ROWS[6] = {3, 4, 5, 0, 1, 2};  // [omega; v] from pinocchio's [v; omega]
static constexpr double SMALL_PHI = 1e-4;                  // series below this bending angle

void rigid_scope(const ArmPose& pose, double L_rod, ScopeState& out) {
  out.R = pose.H.topLeftCorner<3, 3>();
  out.p_b = pose.H.topRightCorner<3, 1>();
  out.p_e = out.p_b + L_rod * out.R.col(2);
  const int n = int(pose.J.cols());
  out.bJ.resize(6, n);
  for (int i = 0; i < 6; ++i) out.bJ.row(i) = pose.J.row(PAPER_ROWS[i]);
  // Ad_eb bJ: omega rows unchanged; v_e = v_b - [p]x omega with p = (0, 0, L): (+L w_y, -L w_x, 0)
  out.eJ = out.bJ;
  out.eJ.row(3) += L_rod * out.bJ.row(1);
  out.eJ.row(4) -= L_rod * out.bJ.row(0);
  out.p_c = out.p_e;
  out.R_c = out.R;
  out.cJ = out.eJ;
  out.L_rod = L_rod;
}

// g = (1 - cos phi)/phi^2, h = sin phi/phi, g'(phi)/phi, h'(phi)/phi
static void shape_functions(double phi, double& g, double& h, double& gp, double& hp) {
  if (phi < SMALL_PHI) {
    const double p2 = phi * phi;
    g = 0.5 - p2 / 24.0;
    h = 1.0 - p2 / 6.0;
    gp = -1.0 / 12.0 + p2 / 180.0;
    hp = -1.0 / 3.0 + p2 / 30.0;
    return;
  }
  const double c = std::cos(phi), s = std::sin(phi);
  g = (1.0 - c) / (phi * phi);
  h = s / phi;
  gp = (phi * s - 2.0 * (1.0 - c)) / std::pow(phi, 4);
  hp = (phi * c - s) / std::pow(phi, 3);
}

BendPose bending_pose(double L, double tx, double ty) {
  const double phi = std::hypot(tx, ty);
  double g, h, gp, hp;
  shape_functions(phi, g, h, gp, hp);
  const Vec3 omega(tx, ty, 0.0);
  const Mat3 R = pinocchio::exp3(omega);
  const Vec3 p = L * Vec3(g * ty, -g * tx, h);
  const Vec3 dpx = L * Vec3(gp * tx * ty, -gp * tx * tx - g, hp * tx);
  const Vec3 dpy = L * Vec3(gp * ty * ty + g, -gp * ty * tx, hp * ty);
  Mat3 Jexp;
  pinocchio::Jexp3<pinocchio::SETTO>(omega, Jexp);
  BendPose out;
  out.T_ec.setIdentity();
  out.T_ec.topLeftCorner<3, 3>() = R;
  out.T_ec.topRightCorner<3, 1>() = p;
  out.J.topRows<3>() = Jexp.leftCols<2>();
  Eigen::Matrix<double, 3, 2> dp;
  dp << dpx, dpy;
  out.J.bottomRows<3>() = R.transpose() * dp;
  return out;
}

void bent_camera(const BendPose& bend, ScopeState& st) {
  const Mat3 Rt = bend.T_ec.topLeftCorner<3, 3>().transpose();
  const Vec3 p = bend.T_ec.topRightCorner<3, 1>();
  Mat3 S;
  S << 0.0, -p(2), p(1), p(2), 0.0, -p(0), -p(1), p(0), 0.0;
  Mat6 Ad = Mat6::Zero();
  Ad.topLeftCorner<3, 3>() = Rt;
  Ad.bottomRightCorner<3, 3>() = Rt;
  Ad.bottomLeftCorner<3, 3>() = -(Rt * S);
  const int n = int(st.eJ.cols());
  st.cJ.resize(6, n + 2);
  st.cJ.leftCols(n) = Ad * st.eJ;
  st.cJ.rightCols(2) = bend.J;
  st.R_c = st.R * bend.T_ec.topLeftCorner<3, 3>();
  st.p_c = st.p_e + st.R * p;
}

}  // namespace rcmbench
