// The interface every RCM formulation implements (SPEC sections 5 and 10): each step, rows over the
// decision vector u (the arm's joints, then the model's extra variables such as lambda_3), equalities
// J u_dot = v (RCM 1-3) or, for an inequality model, J u_dot <= v (the VFI); and where the model puts
// the RCM point. A Python plug-in subclasses RcmModel through the bindings (a trampoline).
#pragma once

#include <memory>
#include <string>

#include "rcmbench/registry.hpp"
#include "rcmbench/scope.hpp"
#include "rcmbench/types.hpp"

namespace rcmbench {

// What a model reads: the shaft (SI, {s}), its extra variable lambda_3 (0 without), the trocar as the
// controller believes it [m]
struct RcmInput {
  const ScopeState* scope = nullptr;
  double lambda3 = 0.0;
  Vec3 p_tro = Vec3::Zero();
};

// What it gives: J (N_rcm x (nq + extra)), v (N_rcm) [m/s, or the rows' units], p_rcm [m], lambda
struct RcmTerms {
  Mat J;
  Vec v;
  Vec3 p_rcm = Vec3::Zero();
  double lambda = 0.0;
};

// The VFI's two forms (rcm.form): rows on the lateral offset inside a polygon (safe in discrete time), or
// today's first-order rate bound on the squared distance (Marinho et al. 2019)
enum class VfiForm { polygon, squared };

// The [rcm] table's fields a bundled model reads (SI: gain [1/s], r_max [m], eta [1/s])
struct RcmOptions {
  double gain = 0.0;
  bool closed_loop = false;
  int n_rcm = 2;
  bool plane_rcm = false;
  bool const_lambda = false;
  double r_max = NaN;
  double eta = 1.0;
  double lambda_min = NaN;  // NaN: no bound
  double lambda_max = NaN;
  VfiForm form = VfiForm::polygon;
  int sides = 16;  // the polygon's sides (VfiForm::polygon)
};

class RcmModel {
 public:
  virtual ~RcmModel() = default;
  virtual RcmTerms terms(const RcmInput& in) const = 0;
  virtual int rows() const = 0;              // N_rcm
  virtual int extra_variables() const { return 0; }
  virtual bool inequality() const { return false; }
  // An inequality model that keeps margins m(u) >= 0 [m] with rows J u_dot <= v (to first order
  // m(u + dt u_dot) >= m(u) - dt v) may have the step check each command against the kinematics one
  // step on: up to corrections() passes, each tightening v by what the linearisation missed
  // (Stepper::correct). margins(): m per row (empty: the model has none to check).
  virtual int corrections() const { return 0; }
  virtual Vec margins(const RcmInput& in) const { return Vec(); }
};

// The trocar's projection onto the shaft axis: lambda = z_b'(p_tro - p_b) / L_rod and the point
// p_b + lambda L_rod z_b [m] (RCM 2's RCM point, and where the models without one measure the error)
struct ShaftPoint {
  double lambda;
  Vec3 p;
};
ShaftPoint trocar_on_shaft(const ScopeState& scope, const Vec3& p_tro);

// The bundled models by their [rcm] model names (rcm1, rcm2, rcm3, vfi, none)
const Registry<RcmModel, RcmOptions>& rcm_models();

}  // namespace rcmbench
