#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

RcmTerms TangentPlane::terms(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const Mat3 n = o_.plane_rcm ? s.R : Mat3::Identity();
  const Vec3 nz = n.col(2);
  RcmTerms out;
  out.lambda = nz.dot(s.p_b - in.p_tro) / nz.dot(s.p_b - s.p_e);
  const double lam = out.lambda;
  out.p_rcm = lam * s.p_e + (1.0 - lam) * s.p_b;
  const Mat J_b = s.R * s.bJ.bottomRows(3);
  const Mat J_e = s.R * s.eJ.bottomRows(3);
  out.J = n.leftCols<2>().transpose() * (lam * J_e + (1.0 - lam) * J_b);
  out.v = Vec::Zero(2);
  return out;
}

}  // namespace rcmbench
