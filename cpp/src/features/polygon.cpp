// The polygon features (paper Sec. V-B): centroid (u_c, v_c) [px], s3 = Z* sqrt(a*/|S|) [mm] from the
// shoelace area S, alpha = (90/pi) atan2(2 mu11, mu20 - mu02) [deg] unwrapped modulo 180 deg towards
// the last value; J_s = G L by the chain rule through the vertices' pixel interaction rows.
#include <cmath>
#include <stdexcept>

#include "rcmbench/camera.hpp"
#include "rcmbench/feature_set.hpp"

namespace rcmbench {

namespace {

constexpr double ALPHA_SCALE = 90.0 / M_PI;

double unwrap_half_turn(double alpha, double previous) {
  if (std::isnan(previous)) return alpha;
  return alpha + 180.0 * std::round((previous - alpha) / 180.0);
}

class Polygon : public FeatureSet {
 public:
  explicit Polygon(const PolygonOptions& o) : o_(o) {
    if (o.n_features != 4 && o.n_features != 2)
      throw std::invalid_argument("engine: the polygon feature set has 4 or 2 features");
  }
  int size() const override { return o_.n_features; }

  FeatureValues features(const FeatureInput& in) const override {
    const Mat& uv = in.uv;
    const int n = int(uv.rows()), nf = o_.n_features;
    double uc = 0.0, vc = 0.0;
    for (int i = 0; i < n; ++i) {
      uc += uv(i, 0);
      vc += uv(i, 1);
    }
    uc /= n;
    vc /= n;
    double S = 0.0;
    Mat G = Mat::Zero(nf, 2 * n);
    for (int i = 0; i < n; ++i) {
      const int j = (i + 1) % n, h = (i - 1 + n) % n;
      S += uv(i, 0) * uv(j, 1) - uv(j, 0) * uv(i, 1);
      G(0, 2 * i) = 1.0 / n;
      G(1, 2 * i + 1) = 1.0 / n;
      if (nf == 4) {
        G(2, 2 * i) = 0.5 * (uv(j, 1) - uv(h, 1));
        G(2, 2 * i + 1) = 0.5 * (uv(h, 0) - uv(j, 0));
      }
    }
    S *= 0.5;
    FeatureValues out;
    out.s.resize(nf);
    out.s(0) = uc;
    out.s(1) = vc;
    if (nf == 4) {
      const double a = std::abs(S);
      const double s3 = 1e3 * o_.z_star * std::sqrt(o_.a_star / a);
      const double sign = S > 0 ? 1.0 : (S < 0 ? -1.0 : 0.0);
      const double k3 = -0.5 * s3 / a * sign;
      double A = 0.0, suu = 0.0, svv = 0.0;
      for (int i = 0; i < n; ++i) {
        const double du = uv(i, 0) - uc, dv = uv(i, 1) - vc;
        A += du * dv;
        suu += du * du;
        svv += dv * dv;
      }
      A = 2.0 * A;
      const double B = suu - svv, r2 = A * A + B * B;
      for (int i = 0; i < n; ++i) {
        const double du = uv(i, 0) - uc, dv = uv(i, 1) - vc;
        G(2, 2 * i) *= k3;
        G(2, 2 * i + 1) *= k3;
        G(3, 2 * i) = ALPHA_SCALE * (B * (2.0 * dv) - A * (2.0 * du)) / r2;
        G(3, 2 * i + 1) = ALPHA_SCALE * (B * (2.0 * du) - A * (-2.0 * dv)) / r2;
      }
      out.s(2) = s3;
      const double prev = in.s_prev.size() > 3 ? in.s_prev(3) : NaN;
      out.s(3) = unwrap_half_turn(ALPHA_SCALE * std::atan2(A, B), prev);
    }
    Vec Z(n);
    for (int i = 0; i < n; ++i) {
      Z(i) = o_.depth_code == 0 ? in.Xc(i, 2) : o_.depth_code == 1 ? o_.z_star : o_.z_star * std::sqrt(o_.a_star / std::abs(S));
      if (o_.depth_scale != 1.0) Z(i) *= o_.depth_scale;
    }
    out.J_s = G * pixel_interaction_rows(uv, Z, o_.fx, o_.fy, o_.cx, o_.cy);
    out.J_t = out.J_s * in.cJ;
    return out;
  }

 private:
  PolygonOptions o_;
};

}  // namespace

template <int N>
static std::unique_ptr<FeatureSet> polygon(const PolygonOptions& options) {
  PolygonOptions o = options;
  o.n_features = N;
  return std::make_unique<Polygon>(o);
}

const Registry<FeatureSet, PolygonOptions>& feature_sets() {
  static const Registry<FeatureSet, PolygonOptions> r("feature set", {{"4dof", polygon<4>}, {"2dof", polygon<2>}});
  return r;
}

}  // namespace rcmbench
