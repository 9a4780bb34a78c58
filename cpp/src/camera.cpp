#include "rcmbench/camera.hpp"

namespace rcmbench {

View look(const Mat& X, const Vec3& p_c, const Mat3& R_c, const Intrinsics& k) {
  View v;
  const int n = int(X.rows());
  v.Xc = (X.rowwise() - p_c.transpose()) * R_c;
  v.uv.resize(n, 2);
  for (int i = 0; i < n; ++i) {
    if (v.Xc(i, 2) <= 0.0) v.behind = true;
    v.uv(i, 0) = k.fx * v.Xc(i, 0) / v.Xc(i, 2) + k.cx;
    v.uv(i, 1) = k.fy * v.Xc(i, 1) / v.Xc(i, 2) + k.cy;
  }
  v.visible = !v.behind;
  for (int i = 0; i < n && v.visible; ++i)
    v.visible = v.Xc(i, 2) > 0.0 && 0.0 <= v.uv(i, 0) && v.uv(i, 0) <= k.width && 0.0 <= v.uv(i, 1) &&
                v.uv(i, 1) <= k.height;
  return v;
}

Mat pixel_interaction_rows(const Mat& uv, const Vec& Z, double fx, double fy, double cx, double cy) {
  const int n = int(uv.rows());
  Mat L(2 * n, 6);
  for (int i = 0; i < n; ++i) {
    const double x = (uv(i, 0) - cx) / fx, y = (uv(i, 1) - cy) / fy, iz = 1.0 / Z(i);
    L.row(2 * i) << fx * (x * y), fx * -(1.0 + x * x), fx * y, fx * -iz, 0.0, fx * (x * iz);
    L.row(2 * i + 1) << fy * (1.0 + y * y), fy * (-x * y), fy * -x, 0.0, fy * -iz, fy * (y * iz);
  }
  return L;
}

}  // namespace rcmbench
