// The pinhole camera at the scope's tip (SPEC section 3): X_c = cR_s (X - p_c), u = fx X/Z + cx,
// v = fy Y/Z + cy [px]; image origin top-left.
#pragma once

#include "rcmbench/types.hpp"

namespace rcmbench {

struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;  // [px]
  double width = 0, height = 0;          // [px]
};

struct View {
  Mat Xc;               // (n, 3) points in {c} [m]
  Mat uv;               // (n, 2) pixels [px]
  bool behind = false;  // some point has Z <= 0 (uv not meaningful)
  bool visible = false; // every point in front and inside [0, W] x [0, H]
};

// the camera at (p_c, R_c = sR_c) looking at points X (n, 3) in {s}
View look(const Mat& X, const Vec3& p_c, const Mat3& R_c, const Intrinsics& k);

// stacked pixel interaction matrices (2n, 6) at depths Z [m], twist [omega; v] in {c}:
// L_u = fx [xy, -(1 + x^2), y, -1/Z, 0, x/Z], L_v = fy [1 + y^2, -xy, -x, 0, -1/Z, y/Z]
Mat pixel_interaction_rows(const Mat& uv, const Vec& Z, double fx, double fy, double cx, double cy);

}  // namespace rcmbench
