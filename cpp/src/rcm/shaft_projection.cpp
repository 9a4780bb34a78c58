#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

RcmTerms ShaftProjection::terms(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const Vec3 z_b = s.R.col(2);
  RcmTerms out;
  out.lambda = z_b.dot(in.p_tro - s.p_b) / s.L_rod;
  const double L_out = out.lambda * s.L_rod;
  out.p_rcm = s.p_b + L_out * z_b;
  Eigen::Matrix<double, 3, 6, Eigen::RowMajor> A = Eigen::Matrix<double, 3, 6, Eigen::RowMajor>::Zero();
  A(0, 1) = L_out;  // [[rcm_p_b]x, I_3] with rcm_p_b = (0, 0, -L_out)
  A(1, 0) = -L_out;
  A.rightCols<3>().setIdentity();
  const int n = o_.n_rcm;
  out.J = (A * s.bJ).topRows(n);
  const Vec3 v = o_.closed_loop ? Vec3(o_.gain * (s.R.transpose() * (in.p_tro - out.p_rcm))) : Vec3::Zero();
  out.v = v.head(n);
  return out;
}

}  // namespace rcmbench
