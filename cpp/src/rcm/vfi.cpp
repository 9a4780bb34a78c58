#include <cmath>
#include <stdexcept>

#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

VectorFieldInequality::VectorFieldInequality(const RcmOptions& o) : o_(o) {
  if (o_.form == VfiForm::polygon) {
    if (o_.sides < 3) throw std::invalid_argument("engine: the VFI polygon needs at least 3 sides");
    normals_.resize(o_.sides, 2);
    for (int k = 0; k < o_.sides; ++k) {
      const double th = 2.0 * M_PI * k / o_.sides;
      normals_(k, 0) = std::cos(th);
      normals_(k, 1) = std::sin(th);
    }
    apothem_ = o_.r_max * std::cos(M_PI / o_.sides);
  }
}

int VectorFieldInequality::rows() const {
  return distance_rows() + (std::isnan(o_.lambda_min) ? 0 : 1) + (std::isnan(o_.lambda_max) ? 0 : 1);
}

// m per row [m]: r_c - n_k' delta (polygon) or (r_max^2 - D) / (2 r_max) (squared), then L_rod (lambda - lambda_min)
// and L_rod (lambda_max - lambda); the rows are J u_dot <= eta m
Vec VectorFieldInequality::margins(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const Vec3 w = in.p_tro - s.p_b;
  Vec m(rows());
  if (o_.form == VfiForm::polygon) {
    const Vec3 bw = s.R.transpose() * w;
    m.head(o_.sides) = (apothem_ - (normals_ * bw.head<2>()).array()).matrix();
  } else {
    const Vec3 z = s.R.col(2), d = w - z.dot(w) * z;
    m(0) = (o_.r_max * o_.r_max - d.dot(d)) / (2.0 * o_.r_max);
  }
  const double L_lam = s.R.col(2).dot(w);  // L_rod lambda_geo [m]
  int k = distance_rows();
  if (!std::isnan(o_.lambda_min)) m(k++) = L_lam - s.L_rod * o_.lambda_min;
  if (!std::isnan(o_.lambda_max)) m(k) = s.L_rod * o_.lambda_max - L_lam;
  return m;
}

RcmTerms VectorFieldInequality::terms(const RcmInput& in) const {
  const ScopeState& s = *in.scope;
  const double r = o_.r_max;
  const Vec3 z = s.R.col(2);
  const Vec3 w = in.p_tro - s.p_b;
  const double a = z.dot(w);
  const Mat J_p = s.R * s.bJ.bottomRows(3);
  const Mat J_w = s.R * s.bJ.topRows(3);
  const Vec3 zxw = z.cross(w);
  const int n_d = distance_rows();
  RcmTerms out;
  out.J.resize(rows(), J_p.cols());
  out.v = o_.eta * margins(in);  // every row: J u_dot <= eta m
  const Eigen::RowVectorXd zJw = zxw.transpose() * J_w;
  if (o_.form == VfiForm::polygon) {
    const Vec3 bw = s.R.transpose() * w;  // the trocar in {b}: delta = its x, y [m]
    Mat3 skew;
    skew << 0.0, -bw.z(), bw.y(), bw.z(), 0.0, -bw.x(), -bw.y(), bw.x(), 0.0;
    const Mat J_delta = (skew * s.bJ.topRows(3) - s.bJ.bottomRows(3)).topRows(2);  // d(b_w)/dt = b_w x b_omega - b_v
    out.J.topRows(n_d) = normals_ * J_delta;
  } else {
    const Vec3 d = w - a * z;
    out.J.row(0) = (-2.0 * (d.transpose() * J_p) - 2.0 * a * zJw) / (2.0 * r);
  }
  out.lambda = a / s.L_rod;
  const Eigen::RowVectorXd dlam = zJw - z.transpose() * J_p;  // L_rod lambda_dot per unit u_dot [m/s]
  int k = n_d;
  if (!std::isnan(o_.lambda_min)) out.J.row(k++) = -dlam;
  if (!std::isnan(o_.lambda_max)) out.J.row(k) = dlam;
  out.p_rcm = s.p_b + a * z;
  return out;
}

}  // namespace rcmbench
