#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

RcmTerms ShaftProjection::terms(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const ShaftPoint rcm = trocar_on_shaft(s, in.p_tro);
  RcmTerms out;
  out.lambda = rcm.lambda;
  out.p_rcm = rcm.p;
  const double L_out = out.lambda * s.L_rod;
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
