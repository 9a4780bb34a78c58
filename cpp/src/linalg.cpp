#include "rcmbench/linalg.hpp"

#include <Eigen/SVD>

namespace rcmbench {

Mat pinv(const Mat& A) {
  const Eigen::Index m = A.rows(), n = A.cols();
  if (m == 0 || n == 0) return Mat::Zero(n, m);
  if (!A.allFinite()) return Mat::Constant(n, m, NaN);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(A), Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Vec& s = svd.singularValues();
  const double cutoff = PINV_RCOND * s.maxCoeff();
  Vec inv = Vec::Zero(s.size());
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s(i) > cutoff) inv(i) = 1.0 / s(i);
  return svd.matrixV() * inv.asDiagonal() * svd.matrixU().transpose();
}

Vec singular_values(const Mat& A) {
  const Eigen::Index k = std::min(A.rows(), A.cols());
  if (k == 0) return Vec(0);
  if (!A.allFinite()) return Vec::Constant(k, NaN);
  const Eigen::MatrixXd a = A;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a);
  return svd.singularValues();
}

}  // namespace rcmbench
