// The interface every visual feature set implements (SPEC section 4): from the target's vertices seen
// by the camera, the features s (in their units: px, px, mm, deg for the bundled sets), J_s (n_f x 6)
// mapping the camera twist [omega; v] in {c} to s_dot, and J_t = J_s cJ_c over the joints.
// A Python plug-in subclasses FeatureSet through the bindings.
#pragma once

#include <memory>
#include <string>

#include "rcmbench/registry.hpp"
#include "rcmbench/types.hpp"

namespace rcmbench {

struct FeatureInput {
  Mat Xc;      // (n, 3) vertices in {c} [m]
  Mat uv;      // (n, 2) their measured pixels [px] (noise included)
  Vec s_prev;  // the last step's features (NaN before the first)
  Mat cJ;      // the camera's body Jacobian, 6 x (nq + nb)
};

struct FeatureValues {
  Vec s;
  Mat J_s;  // n_f x 6
  Mat J_t;  // n_f x (nq + nb)
};

class FeatureSet {
 public:
  virtual ~FeatureSet() = default;
  virtual FeatureValues features(const FeatureInput& in) const = 0;
  virtual int size() const = 0;  // n_f
};

// The bundled polygon sets' numbers: n_f (4: u_c, v_c, s3, alpha; 2: u_c, v_c), Z* [m], a* [px^2],
// the depth model of J_s (0 true Z, 1 Z*, 2 Z* sqrt(a*/|S|)) times depth_scale, and the controller's
// camera (fx, fy, cx, cy) [px]
struct PolygonOptions {
  int n_features = 4;
  double z_star = 0.0, a_star = 0.0;
  int depth_code = 0;
  double depth_scale = 1.0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// The bundled feature sets by name (4dof, 2dof)
const Registry<FeatureSet, PolygonOptions>& feature_sets();

}  // namespace rcmbench
