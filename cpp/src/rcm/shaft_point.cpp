#include "rcmbench/rcm_model.hpp"

namespace rcmbench {

ShaftPoint trocar_on_shaft(const ScopeState& s, const Vec3& p_tro) {
  const Vec3 z_b = s.R.col(2);
  const double lambda = z_b.dot(p_tro - s.p_b) / s.L_rod;
  return {lambda, s.p_b + (lambda * s.L_rod) * z_b};
}

}  // namespace rcmbench
