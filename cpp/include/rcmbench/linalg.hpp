// The linear algebra the laws share.
#pragma once

#include "rcmbench/types.hpp"

namespace rcmbench {

constexpr double PINV_RCOND = 1e-10;  // singular values below this fraction of the largest count as zero

// Moore-Penrose pseudoinverse with the numerical-rank cut-off PINV_RCOND (no damping), as
// numpy.linalg.pinv(A, rcond=PINV_RCOND); NaN for a non-finite A; (n x m) zeros for an empty A
Mat pinv(const Mat& A);

// singular values, largest first (NaN for a non-finite A; empty for an empty A): one-sided Jacobi
// (Hestenes) on the shorter side's vectors, rotated pairwise until orthogonal (|a_p . a_q| <= 1e-15
// |a_p| |a_q|; a vector below 1e-16 |A|_F is zero to round-off, left as it is), their norms the singular
// values; on the stack up to 16 x 16, Eigen's JacobiSVD beyond
Vec singular_values(const Mat& A);

}  // namespace rcmbench
