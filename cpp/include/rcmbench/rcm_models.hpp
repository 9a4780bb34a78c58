// The bundled RCM models (one source file each under cpp/src/rcm/).
#pragma once

#include "rcmbench/rcm_model.hpp"

namespace rcmbench {

// RCM 1, tangent plane (Azimian 2010): lambda_1 = n_z'(p_b - p_tro) / n_z'(p_b - p_e),
// p_rcm = lambda_1 p_e + (1 - lambda_1) p_b, J = [n_x'; n_y'] (lambda_1 J_e + (1 - lambda_1) J_b), v = 0;
// n = I (plane "s") or R (plane "rcm")
class TangentPlane : public RcmModel {
 public:
  explicit TangentPlane(const RcmOptions& o) : o_(o) {}
  RcmTerms terms(const RcmInput& in) const override;
  int rows() const override { return 2; }

 private:
  RcmOptions o_;
};

// RCM 2, projection onto the shaft (Sandoval 2017): lambda_2 = z_b'(p_tro - p_b) / L_rod,
// J = ([[rcm_p_b]x, I] bJ)[:n_rcm] with rcm_p_b = (0, 0, -L_out); closed loop v = K R'(p_tro - p_rcm)
class ShaftProjection : public RcmModel {
 public:
  explicit ShaftProjection(const RcmOptions& o) : o_(o) {}
  RcmTerms terms(const RcmInput& in) const override;
  int rows() const override { return o_.n_rcm; }

 private:
  RcmOptions o_;
};

// RCM 3, virtual joint lambda_3 (Aghakhani 2013): p_rcm = p_b + lambda_3 (p_e - p_b),
// J = [J_b + lambda_3 (J_e - J_b), p_e - p_b] in {s} (N_rcm = 3) or its first two rows in {rcm}
// (N_rcm = 2); closed loop v = K (p_tro - p_rcm); const_lambda zeroes lambda_3's column
class VirtualJoint : public RcmModel {
 public:
  explicit VirtualJoint(const RcmOptions& o) : o_(o) {}
  RcmTerms terms(const RcmInput& in) const override;
  int rows() const override { return o_.n_rcm; }
  int extra_variables() const override { return 1; }

 private:
  RcmOptions o_;
};

// RCM 4, the vector-field inequality: the shaft within r_max of the trocar, as inequality rows [m/s].
// Form polygon (default; safe in discrete time): the trocar's lateral offset in {b},
// delta = [x_b'; y_b'] (p_tro - p_b), with delta_dot = ([b_w]x, -I) bJ_b u_dot (rows x, y; b_w = R'(p_tro - p_b)),
// kept inside the regular polygon of `sides` sides inscribed in the r_max disc (apothem r_c = r_max cos(pi/N)):
// n_k' J_delta u_dot <= eta (r_c - n_k' delta), n_k = (cos 2 pi k/N, sin 2 pi k/N). Linear in delta, so one
// step of dt with eta dt <= 1 lands inside to first order from any start, d = 0 included (a discrete-time
// control barrier function, Agrawal and Sreenath 2017; the polygon: Ben-Tal and Nemirovski 2001).
// Form squared (Marinho et al. 2019): D = |d|^2, d = w - (z'w) z, w = p_tro - p_b,
// J_D = -2 d' J_pb - 2 a (z x w)' J_w; row J_D / (2 r_max) <= eta (r_max^2 - D) / (2 r_max): J_D = 0 at d = 0,
// so the row is empty where a run starts. Either: optional insertion bounds on lambda_geo in m/s along the shaft.
// The polygon form's margins m_k = r_c - n_k' delta (and L (lambda - lambda_min), L (lambda_max - lambda))
// let the step correct a command whose second-order motion would carry the shaft out (Stepper::step)
class VectorFieldInequality : public RcmModel {
 public:
  explicit VectorFieldInequality(const RcmOptions& o);
  RcmTerms terms(const RcmInput& in) const override;
  int rows() const override;
  bool inequality() const override { return true; }
  int corrections() const override { return o_.form == VfiForm::polygon ? CORRECTIONS : 0; }
  Vec margins(const RcmInput& in) const override;

  static constexpr int CORRECTIONS = 8;  // passes at most per step (each shrinks the shortfall ~5x, measured)

 private:
  int distance_rows() const { return o_.form == VfiForm::polygon ? o_.sides : 1; }
  RcmOptions o_;
  Mat normals_;  // (sides, 2): n_k = (cos 2 pi k/N, sin 2 pi k/N)
  double apothem_ = 0.0;  // r_max cos(pi/N) [m]
};

// No RCM at all: no rows; p_rcm the trocar's projection onto the shaft
class FreeCamera : public RcmModel {
 public:
  explicit FreeCamera(const RcmOptions& o) {}
  RcmTerms terms(const RcmInput& in) const override;
  int rows() const override { return 0; }
};

}  // namespace rcmbench
