#include "rcmbench/linalg.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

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
  constexpr int MAX = 16;
  const bool rows = A.rows() <= A.cols();  // orthogonalise the shorter side's vectors
  const int r = int(k), n = int(rows ? A.cols() : A.rows());
  if (n > MAX) {
    const Eigen::MatrixXd a = A;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(a);
    return svd.singularValues();
  }
  double B[MAX * MAX];
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < n; ++j) B[i * n + j] = rows ? A(i, j) : A(j, i);
  double frob2 = 0.0;  // |A|_F^2: a vector below 1e-32 of it is zero to round-off (no rotation can orthogonalise it)
  for (int i = 0; i < r * n; ++i) frob2 += B[i] * B[i];
  const double zero = 1e-32 * frob2;
  for (int sweep = 0; sweep < 60; ++sweep) {
    bool rotated = false;
    for (int p = 0; p < r - 1; ++p)
      for (int q = p + 1; q < r; ++q) {
        double a = 0.0, b = 0.0, g = 0.0;
        for (int j = 0; j < n; ++j) {
          a += B[p * n + j] * B[p * n + j];
          b += B[q * n + j] * B[q * n + j];
          g += B[p * n + j] * B[q * n + j];
        }
        if (g == 0.0 || a <= zero || b <= zero || std::fabs(g) <= 1e-15 * std::sqrt(a * b)) continue;
        rotated = true;
        const double zeta = (b - a) / (2.0 * g);
        const double t = (zeta >= 0.0 ? 1.0 : -1.0) / (std::fabs(zeta) + std::sqrt(1.0 + zeta * zeta));
        const double c = 1.0 / std::sqrt(1.0 + t * t), sn = c * t;
        for (int j = 0; j < n; ++j) {
          const double x = B[p * n + j], y = B[q * n + j];
          B[p * n + j] = c * x - sn * y;
          B[q * n + j] = sn * x + c * y;
        }
      }
    if (!rotated) break;
  }
  Vec s(r);
  for (int i = 0; i < r; ++i) {
    double nn = 0.0;
    for (int j = 0; j < n; ++j) nn += B[i * n + j] * B[i * n + j];
    s(i) = std::sqrt(nn);
  }
  std::sort(s.data(), s.data() + r, [](double x, double y) { return x > y; });
  return s;
}

}  // namespace rcmbench
