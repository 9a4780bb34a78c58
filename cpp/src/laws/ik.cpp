#include "rcmbench/laws.hpp"
#include "rcmbench/linalg.hpp"

namespace rcmbench {

LawResult RcmInverseKinematics::solve(const Problem& p) const {
  const double L_in = (1.0 - p.lambda) * p.L_rod;
  Mat M = Mat::Zero(6, 4);  // cV_c = M [omega_z, v_x, v_y, v_z] with the RCM held at depth L_in
  M(2, 0) = 1.0;
  M(1, 1) = 1.0 / L_in;
  M(3, 1) = 1.0;
  M(0, 2) = -1.0 / L_in;
  M(4, 2) = 1.0;
  M(5, 3) = 1.0;
  const Vec xi = pinv(p.J_s * M) * p.sdot;
  Mat A = Mat::Identity(6, 6);  // bV_b = [[I, 0], [[b_p_c]x, I]] cV_c, b_p_c = (0, 0, L_rod)
  A(3, 1) = -p.L_rod;
  A(4, 0) = p.L_rod;
  const Vec V_b = A * (M * xi);
  const Mat Jp = pinv(p.bJ);
  LawResult r;
  r.u_dot = Jp * V_b;
  if ((p.u_pref.array() != 0.0).any()) r.u_dot += p.u_pref - Jp * (p.bJ * p.u_pref);
  return r;
}

}  // namespace rcmbench
