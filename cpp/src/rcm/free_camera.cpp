#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

RcmTerms FreeCamera::terms(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const ShaftPoint rcm = trocar_on_shaft(s, in.p_tro);
  RcmTerms out;
  out.lambda = rcm.lambda;
  out.p_rcm = rcm.p;
  out.J.resize(0, s.bJ.cols());
  out.v.resize(0);
  return out;
}

}  // namespace rcmbench
