#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

RcmTerms FreeCamera::terms(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const Vec3 z_b = s.R.col(2);
  RcmTerms out;
  out.lambda = z_b.dot(in.p_tro - s.p_b) / s.L_rod;
  out.p_rcm = s.p_b + out.lambda * s.L_rod * z_b;
  out.J.resize(0, s.bJ.cols());
  out.v.resize(0);
  return out;
}

}  // namespace rcmbench
