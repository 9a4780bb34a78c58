// daqp through its C API (daqp_quadprog, daqp_default_settings): min 1/2 x'H2 x + f'x s.t. the first n
// entries of lower/upper as simple bounds and lower[n:] <= A x <= upper[n:], the first m_eq rows of A
// equalities. Costs in the paper are x'Wx (no 1/2): the helpers below apply the factor 2.
#pragma once

#include "rcmbench/types.hpp"

namespace rcmbench {

struct QpSolution {
  Vec x;             // NaN unless daqp reports an optimum (exitflag 1) with finite entries
  int exitflag = 0;  // daqp's
};

// H2, f and A are read only; upper and lower are taken (daqp's presolve may tighten the bounds in place)
QpSolution solve_qp(const Mat& H2, const Vec& f, const Mat& A, Vec upper, Vec lower, int m_eq);

// daqp's constraint arrays for the box lb <= x <= ub and the rows l1 <= A1 x <= u1, l2 <= A2 x <= u2:
// A = [A1; A2], upper = [ub; u1; u2], lower = [lb; l1; l2]
struct QpRows {
  Mat A;
  Vec upper, lower;
};
QpRows qp_rows(const Vec& lb, const Vec& ub, const Mat& A1, const Vec& l1, const Vec& u1, const Mat& A2,
               const Vec& l2, const Vec& u2);

// daqp's (H2, f) of (x - u_pref)' W_u (x - u_pref): (2 diag(W_u), -2 W_u u_pref)
void effort_cost(const Vec& W_u, const Vec& u_pref, Mat& H2, Vec& f);
// daqp's (H2, f) of ||J x - b||^2_w + (x - u_pref)' W_u (x - u_pref): (2 (J'WJ + W_u), -2 J'Wb - 2 W_u u_pref)
void tracking_cost(const Mat& J, const Vec& b, const Vec& w, const Vec& W_u, const Vec& u_pref, Mat& H2, Vec& f);

}  // namespace rcmbench
