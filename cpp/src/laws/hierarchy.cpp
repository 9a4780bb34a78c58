// The RCM-first hierarchy: QP 3's two levels, and the fallback of QP 1 and QP 2.
// Equality rows: level 1 min ||J_rcm u - v||^2_Wrcm + (u - u_pref)' W_u (u - u_pref), box -> u_rcm;
// level 2 over u = u_rcm + N u_t, N = I - J_rcm^+ J_rcm: min ||J_t u - s_dot||^2_Ws + (u - u_pref)' W_u
// (u - u_pref) + eps ||u_t||^2 (eps = 1e-9 x the mean positive diagonal), rows lb - u_rcm <= N u_t <= ub - u_rcm.
// <= rows: level 1 the rows' least violation w* >= 0, level 2 QP 2 under J_rcm u <= v + w*.
#include <algorithm>

#include "rcmbench/laws.hpp"
#include "rcmbench/linalg.hpp"
#include "rcmbench/qp.hpp"

namespace rcmbench {

constexpr double PROXIMAL = 1e-9;

static Mat no_rows(Eigen::Index n) { return Mat(0, n); }

HierarchyResult rcm_first(const Problem& p) {
  const Eigen::Index n = p.W_u.size();
  HierarchyResult out;
  Vec u_rcm = Vec::Zero(n);
  if (p.J_rcm.rows()) {
    Mat H2;
    Vec f;
    tracking_cost(p.J_rcm, p.v_rcm, p.W_rcm, p.W_u, p.u_pref, H2, f);
    QpSolution s = solve_qp(H2, f, no_rows(n), p.ub, p.lb, 0);
    if (!s.x.allFinite()) return {Vec::Zero(n), Level::level1_failed, s.exitflag};
    u_rcm = s.x;
  }
  const Mat N = p.J_rcm.rows() ? Mat(Mat::Identity(n, n) - pinv(p.J_rcm) * p.J_rcm) : Mat(Mat::Identity(n, n));
  const Mat JW = p.J_t.transpose() * p.W_s.asDiagonal();
  Mat H = JW * p.J_t;
  H.diagonal() += p.W_u;
  Vec r = p.J_t * u_rcm;
  r -= p.sdot;
  Mat H2 = N.transpose() * H * N;
  double sum = 0.0;
  int k = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    if (H2(i, i) > 0.0) sum += H2(i, i), ++k;
  H2.diagonal().array() += PROXIMAL * std::max(k ? sum / k : 0.0, 1e-12);
  Vec g = JW * r;
  g += p.W_u.asDiagonal() * (((p.u_pref.array() != 0.0).any()) ? Vec(u_rcm - p.u_pref) : u_rcm);
  const Vec f2 = (2.0 * N).transpose() * g;
  const Vec upper_rows = p.ub - u_rcm, lower_rows = p.lb - u_rcm;
  QpRows rows = qp_rows(Vec::Constant(n, -Inf), Vec::Constant(n, Inf), N, lower_rows, upper_rows, no_rows(n), Vec(0),
                        Vec(0));
  QpSolution s = solve_qp(2.0 * H2, f2, rows.A, std::move(rows.upper), std::move(rows.lower), 0);
  if (!s.x.allFinite()) return {u_rcm, Level::level2_failed, s.exitflag};
  return {u_rcm + N * s.x, Level::ok, s.exitflag};
}

// QP 2 with the rows J_rcm u <= h
static QpSolution task_qp_under_rows(const Problem& p, const Vec& h) {
  Mat H2;
  Vec f;
  tracking_cost(p.J_t, p.sdot, p.W_s, p.W_u, p.u_pref, H2, f);
  const Eigen::Index n = p.W_u.size();
  QpRows rows = qp_rows(p.lb, p.ub, p.J_rcm, Vec::Constant(h.size(), -Inf), h, no_rows(n), Vec(0), Vec(0));
  return solve_qp(H2, f, rows.A, std::move(rows.upper), std::move(rows.lower), 0);
}

HierarchyResult rcm_first_inequality(const Problem& p) {
  const Eigen::Index n = p.W_u.size(), m = p.J_rcm.rows();
  Vec w = Vec::Zero(m), u1 = Vec::Zero(n);
  if (m) {
    Mat H2 = Mat::Zero(n + m, n + m);
    Vec f = Vec::Zero(n + m), lo(n + m), hi(n + m);
    Mat A = Mat::Zero(m, n + m);
    for (Eigen::Index i = 0; i < n; ++i) {
      H2(i, i) = 2.0 * p.W_u(i);
      f(i) = -2.0 * p.W_u(i) * p.u_pref(i);
      lo(i) = p.lb(i);
      hi(i) = p.ub(i);
    }
    for (Eigen::Index j = 0; j < m; ++j) {
      H2(n + j, n + j) = 2.0 * p.W_rcm(j);
      lo(n + j) = 0.0;
      hi(n + j) = Inf;
      A.row(j).head(n) = p.J_rcm.row(j);
      A(j, n + j) = -1.0;
    }
    QpRows rows = qp_rows(lo, hi, A, Vec::Constant(m, -Inf), p.v_rcm, no_rows(n + m), Vec(0), Vec(0));
    QpSolution s = solve_qp(H2, f, rows.A, std::move(rows.upper), std::move(rows.lower), 0);
    if (!s.x.allFinite()) return {Vec::Zero(n), Level::level1_failed, s.exitflag};
    u1 = s.x.head(n);
    for (Eigen::Index j = 0; j < m; ++j) w(j) = std::max(s.x(n + j), 0.0);
  }
  QpSolution s = task_qp_under_rows(p, p.v_rcm + w);
  if (!s.x.allFinite()) return {u1, Level::level2_failed, s.exitflag};
  return {s.x, Level::ok, s.exitflag};
}

std::string level_note(const HierarchyResult& r) {
  switch (r.level) {
    case Level::level1_failed:
      return "level 1 failed (daqp exitflag " + std::to_string(r.exitflag) + ")";
    case Level::level2_failed:
      return "level 2 failed (daqp exitflag " + std::to_string(r.exitflag) + "); RCM level only";
    case Level::ok:
      break;
  }
  return "";
}

LawResult HierarchicalQp::solve(const Problem& p) const {
  const HierarchyResult h = p.rcm_inequality ? rcm_first_inequality(p) : rcm_first(p);
  LawResult r;
  r.note = level_note(h);
  if (h.level == Level::level1_failed) {
    r.u_dot = Vec::Zero(p.W_u.size());
    r.status = SolveStatus::failed;
  } else {
    r.u_dot = h.u_dot;
    r.status = r.note.empty() ? SolveStatus::ok : SolveStatus::fallback;
  }
  return r;
}

}  // namespace rcmbench
