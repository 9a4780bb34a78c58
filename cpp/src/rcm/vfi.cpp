#include <cmath>

#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

int VectorFieldInequality::rows() const {
  return 1 + (std::isnan(o_.lambda_min) ? 0 : 1) + (std::isnan(o_.lambda_max) ? 0 : 1);
}

RcmTerms VectorFieldInequality::terms(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const double r = o_.r_max, eta = o_.eta;
  const Vec3 z = s.R.col(2);
  const Vec3 w = in.p_tro - s.p_b;
  const double a = z.dot(w);
  const Vec3 d = w - a * z;
  const double D = d.dot(d);
  const Vec3 zxw = z.cross(w);
  const Mat J_p = s.R * s.bJ.bottomRows(3);
  const Mat J_w = s.R * s.bJ.topRows(3);
  const int m = rows();
  RcmTerms out;
  out.J.resize(m, J_p.cols());
  out.v.resize(m);
  const Eigen::RowVectorXd zJw = zxw.transpose() * J_w;
  out.J.row(0) = (-2.0 * (d.transpose() * J_p) - 2.0 * a * zJw) / (2.0 * r);
  out.v(0) = eta * (r * r - D) / (2.0 * r);
  out.lambda = a / s.L_rod;
  const Eigen::RowVectorXd dlam = zJw - z.transpose() * J_p;  // L_rod lambda_dot per unit u_dot [m/s]
  int k = 1;
  if (!std::isnan(o_.lambda_min)) {
    out.J.row(k) = -dlam;
    out.v(k) = eta * s.L_rod * (out.lambda - o_.lambda_min);
    ++k;
  }
  if (!std::isnan(o_.lambda_max)) {
    out.J.row(k) = dlam;
    out.v(k) = eta * s.L_rod * (o_.lambda_max - out.lambda);
  }
  out.p_rcm = s.p_b + a * z;
  return out;
}

}  // namespace rcmbench
