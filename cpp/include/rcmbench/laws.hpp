// The bundled laws (one source file per family under cpp/src/laws/).
#pragma once

#include "rcmbench/law.hpp"

namespace rcmbench {

// PI 1 (Aghakhani 2013): u = J^+ [s_dot; v] + (I - J^+ J) u_pref, J = [J_t; J_rcm]
struct StackedPseudoinverse : Law {
  LawResult solve(const Problem& p) const override;
};

// PI 2: u_rcm = J_rcm^+ v, N = I - J_rcm^+ J_rcm, u = u_rcm + N (J_t N)^+ (s_dot - J_t u_rcm) + posture
struct NullSpacePseudoinverse : Law {
  LawResult solve(const Problem& p) const override;
};

// QP 1 (Huang 2025): min (u - u_pref)' W_u (u - u_pref) s.t. J_rcm u = v (or <= v), J_t u = s_dot, box;
// QP 2 (Zhou 2025): min ||J_t u - s_dot||^2_Ws + (u - u_pref)' W_u (u - u_pref) s.t. J_rcm u = v (<= v), box.
// When infeasible: the RCM-first hierarchy (QP 3's levels), flagged as a fallback.
class TaskQp : public Law {
 public:
  TaskQp(bool task_as_cost, std::string label) : task_as_cost_(task_as_cost), label_(std::move(label)) {}
  LawResult solve(const Problem& p) const override;

 private:
  bool task_as_cost_;
  std::string label_;
};

// QP 3 (Colan 2023): level 1 the RCM (least squares, or least violation of <= rows), level 2 the task
// in its null space (or under the rows relaxed by level 1's violation)
struct HierarchicalQp : Law {
  LawResult solve(const Problem& p) const override;
};

// IK (Zhou 2025): the camera twist restricted to a held RCM, mapped to {b}, then bJ^+ (rigid scope)
struct RcmInverseKinematics : Law {
  LawResult solve(const Problem& p) const override;
};

// The RCM-first hierarchy's outcome: the command, and what failed
enum class Level { ok, level1_failed, level2_failed };
struct HierarchyResult {
  Vec u_dot;
  Level level = Level::ok;
  int exitflag = 1;  // daqp's, of the failing level
};
HierarchyResult rcm_first(const Problem& p);             // equality RCM rows
HierarchyResult rcm_first_inequality(const Problem& p);  // <= rows
std::string level_note(const HierarchyResult& r);

}  // namespace rcmbench
