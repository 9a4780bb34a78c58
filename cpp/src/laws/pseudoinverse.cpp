#include "rcmbench/laws.hpp"
#include "rcmbench/linalg.hpp"

namespace rcmbench {

static bool any_nonzero(const Vec& x) { return (x.array() != 0.0).any(); }

LawResult StackedPseudoinverse::solve(const Problem& p) const {
  Mat J(p.J_t.rows() + p.J_rcm.rows(), p.J_t.cols());
  J << p.J_t, p.J_rcm;
  Vec b(p.sdot.size() + p.v_rcm.size());
  b << p.sdot, p.v_rcm;
  const Mat Jp = pinv(J);
  LawResult r;
  r.u_dot = Jp * b;
  if (any_nonzero(p.u_pref)) r.u_dot += p.u_pref - Jp * (J * p.u_pref);
  return r;
}

LawResult NullSpacePseudoinverse::solve(const Problem& p) const {
  LawResult r;
  if (p.J_rcm.rows() == 0) {
    const Mat Jp = pinv(p.J_t);
    r.u_dot = Jp * p.sdot;
    if (any_nonzero(p.u_pref)) r.u_dot += p.u_pref - Jp * (p.J_t * p.u_pref);
    return r;
  }
  const Mat Jr_pinv = pinv(p.J_rcm);
  const Vec u_rcm = Jr_pinv * p.v_rcm;
  const Mat N = Mat::Identity(p.J_t.cols(), p.J_t.cols()) - Jr_pinv * p.J_rcm;
  const Mat JN = p.J_t * N;
  const Mat JN_pinv = pinv(JN);
  const Vec u_t = JN_pinv * (p.sdot - p.J_t * u_rcm);
  r.u_dot = u_rcm + N * u_t;
  if (any_nonzero(p.u_pref)) r.u_dot += N * (p.u_pref - JN_pinv * (JN * p.u_pref));
  return r;
}

}  // namespace rcmbench
