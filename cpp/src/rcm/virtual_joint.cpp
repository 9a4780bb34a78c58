#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

RcmTerms VirtualJoint::terms(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const double lam = in.lambda3;
  const Mat J_b = s.R * s.bJ.bottomRows(3);
  const Mat J_e = s.R * s.eJ.bottomRows(3);
  const int n = int(J_b.cols());
  const Vec3 d = s.p_e - s.p_b;
  RcmTerms out;
  out.lambda = lam;
  out.p_rcm = s.p_b + lam * d;
  Mat J(3, n + 1);
  J.leftCols(n) = J_b + lam * (J_e - J_b);
  J.col(n) = o_.const_lambda ? Vec3::Zero() : d;
  const Vec3 v = o_.closed_loop ? Vec3(o_.gain * (in.p_tro - out.p_rcm)) : Vec3::Zero();
  if (o_.n_rcm == 2) {
    out.J = (s.R.transpose() * J).topRows(2);
    out.v = (s.R.transpose() * v).head(2);
  } else {
    out.J = J;
    out.v = v;
  }
  return out;
}

}  // namespace rcmbench
