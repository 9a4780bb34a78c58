#include "rcmbench/qp.hpp"

#include <algorithm>
#include <vector>

extern "C" {
#include "api.h"
}

namespace rcmbench {

constexpr int EQUALITY = 5;  // daqp's sense flag of an equality row

QpSolution solve_qp(const Mat& H2, const Vec& f, const Mat& A, Vec upper, Vec lower, int m_eq) {
  const int n = int(H2.rows()), m = int(upper.size()), mA = int(A.rows());
  constexpr int SMALL = 64;  // constraint counts up to this need no heap for daqp's sense flags and multipliers
  int sense_small[SMALL];
  double lam_small[SMALL];
  std::vector<int> sense_big;
  std::vector<double> lam_big;
  int* sense = sense_small;
  double* lam = lam_small;
  if (m > SMALL) {
    sense_big.assign(std::size_t(m), 0);
    lam_big.assign(std::size_t(m), 0.0);
    sense = sense_big.data();
    lam = lam_big.data();
  }
  std::fill(sense, sense + m, 0);
  for (int i = 0; i < m_eq; ++i) sense[m - mA + i] = EQUALITY;
  QpSolution out;
  out.x.resize(n);
  DAQPProblem qp{};
  qp.n = n;
  qp.m = m;
  qp.ms = m - mA;
  // daqp's C API takes non-const pointers; it reads H, f and A (only its presolve writes, to the bounds)
  qp.H = const_cast<double*>(H2.data());
  qp.f = const_cast<double*>(f.data());
  qp.A = mA ? const_cast<double*>(A.data()) : nullptr;
  qp.bupper = m ? upper.data() : nullptr;
  qp.blower = m ? lower.data() : nullptr;
  qp.sense = m ? sense : nullptr;
  qp.break_points = nullptr;
  qp.nh = 0;
  qp.problem_type = 0;
  DAQPSettings settings;
  daqp_default_settings(&settings);
  DAQPResult res{};
  res.x = out.x.data();
  res.lam = lam;
  daqp_quadprog(&res, &qp, &settings);
  out.exitflag = res.exitflag;
  if (out.exitflag != 1 || !out.x.allFinite()) out.x.setConstant(NaN);
  return out;
}

QpRows qp_rows(const Vec& lb, const Vec& ub, const Mat& A1, const Vec& l1, const Vec& u1, const Mat& A2,
               const Vec& l2, const Vec& u2) {
  const Eigen::Index n = lb.size(), m1 = A1.rows(), m2 = A2.rows();
  QpRows r;
  r.A.resize(m1 + m2, n);
  if (m1) r.A.topRows(m1) = A1;
  if (m2) r.A.bottomRows(m2) = A2;
  r.upper.resize(n + m1 + m2);
  r.lower.resize(n + m1 + m2);
  r.upper << ub, u1, u2;
  r.lower << lb, l1, l2;
  return r;
}

void effort_cost(const Vec& W_u, const Vec& u_pref, Mat& H2, Vec& f) {
  const Eigen::Index n = W_u.size();
  H2 = Mat::Zero(n, n);
  H2.diagonal() = 2.0 * W_u;
  f = Vec::Zero(n);
  for (Eigen::Index i = 0; i < n; ++i) f(i) -= 2.0 * W_u(i) * u_pref(i);
}

void tracking_cost(const Mat& J, const Vec& b, const Vec& w, const Vec& W_u, const Vec& u_pref, Mat& H2, Vec& f) {
  const Mat JW = J.transpose() * w.asDiagonal();
  f = JW * b;
  f *= -2.0;
  Mat H = JW * J;
  if ((u_pref.array() != 0.0).any())
    for (Eigen::Index i = 0; i < f.size(); ++i) f(i) -= 2.0 * W_u(i) * u_pref(i);
  H.diagonal() += W_u;
  H2 = 2.0 * H;
}

}  // namespace rcmbench
