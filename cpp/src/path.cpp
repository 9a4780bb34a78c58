#include "rcmbench/path.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rcmbench {

Vec3 path_position(const PathSpec& path, double t) {
  const Vec& q = path.params;
  const Vec3 c = q.head<3>();
  switch (path.kind) {
    case PathKind::stationary:
      return c;
    case PathKind::line: {
      const double T = q(6);
      return c + (Vec3(q.segment<3>(3)) - c) * (std::min(std::max(t, 0.0), T) / T);
    }
    case PathKind::helix: {
      const double r = q(3), w = q(4), phi = q(5), rise = q(6), T = q(7), a = w * t + phi;
      return c + Vec3(r * std::cos(a), r * std::sin(a), rise * t / T);
    }
    case PathKind::figure_eight: {
      const double a = q(3), b = q(4), w = q(5);
      return c + Vec3(a * std::sin(w * t), 0.5 * b * std::sin(2.0 * w * t), 0.0);
    }
    case PathKind::python:
      break;
  }
  throw std::invalid_argument("engine: this path is evaluated by Python; the step needs its position");
}

}  // namespace rcmbench
