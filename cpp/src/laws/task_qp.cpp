// QP 1 and QP 2 on either kind of RCM rows, with the RCM-first fallback when their QP fails.
#include "rcmbench/laws.hpp"
#include "rcmbench/qp.hpp"

namespace rcmbench {

LawResult TaskQp::solve(const Problem& p) const {
  const Eigen::Index n = p.W_u.size(), m = p.J_rcm.rows();
  Mat H2;
  Vec f;
  if (task_as_cost_)
    tracking_cost(p.J_t, p.sdot, p.W_s, p.W_u, p.u_pref, H2, f);
  else
    effort_cost(p.W_u, p.u_pref, H2, f);
  const Mat none(0, n);
  const Vec empty(0);
  QpRows rows;
  int m_eq;
  if (!p.rcm_inequality && !task_as_cost_) {  // [J_rcm; J_t] u = [v; s_dot]
    rows = qp_rows(p.lb, p.ub, p.J_rcm, p.v_rcm, p.v_rcm, p.J_t, p.sdot, p.sdot);
    m_eq = int(m + p.J_t.rows());
  } else if (!p.rcm_inequality) {  // J_rcm u = v
    rows = qp_rows(p.lb, p.ub, p.J_rcm, p.v_rcm, p.v_rcm, none, empty, empty);
    m_eq = int(m);
  } else if (!task_as_cost_) {  // J_t u = s_dot, then J_rcm u <= v
    rows = qp_rows(p.lb, p.ub, p.J_t, p.sdot, p.sdot, p.J_rcm, Vec::Constant(m, -Inf), p.v_rcm);
    m_eq = int(p.J_t.rows());
  } else {  // J_rcm u <= v
    rows = qp_rows(p.lb, p.ub, p.J_rcm, Vec::Constant(m, -Inf), p.v_rcm, none, empty, empty);
    m_eq = 0;
  }
  const QpSolution s = solve_qp(H2, f, rows.A, std::move(rows.upper), std::move(rows.lower), m_eq);
  LawResult r;
  if (s.x.allFinite()) {
    r.u_dot = s.x;
    return r;
  }
  const HierarchyResult h = p.rcm_inequality ? rcm_first_inequality(p) : rcm_first(p);
  const std::string why = label_ + " infeasible (daqp exitflag " + std::to_string(s.exitflag) + ")";
  const std::string note = level_note(h);
  if (h.level == Level::level1_failed) {
    r.u_dot = Vec::Zero(n);
    r.status = SolveStatus::failed;
    r.note = why + "; fallback " + note + "; holding still";
  } else {
    r.u_dot = h.u_dot;
    r.status = SolveStatus::fallback;
    r.note = why + "; RCM-first fallback" + (note.empty() ? "" : " (" + note + ")");
  }
  return r;
}

}  // namespace rcmbench
