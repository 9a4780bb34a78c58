// The engine's vocabulary: Eigen types (row-major dynamic matrices, as numpy's C order) and constants.
// SI units inside: m, rad, s; features in the paper's (px, px, mm, deg).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>

namespace rcmbench {

using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vec = Eigen::VectorXd;
using Mat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
using Vec3 = Eigen::Vector3d;
using Mat6 = Eigen::Matrix<double, 6, 6, Eigen::RowMajor>;
using Mat4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;

constexpr double NaN = std::numeric_limits<double>::quiet_NaN();
constexpr double Inf = std::numeric_limits<double>::infinity();
constexpr double M_TO_MM = 1e3;

inline bool all_finite(const Eigen::Ref<const Mat>& a) { return a.allFinite(); }
inline bool all_finite(const Eigen::Ref<const Vec>& a) { return a.allFinite(); }

}  // namespace rcmbench
