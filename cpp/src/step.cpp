#include "rcmbench/step.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "rcmbench/linalg.hpp"

namespace rcmbench {

namespace {

using Clock = std::chrono::steady_clock;

double ns_since(Clock::time_point t0) { return double(std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count()); }

std::string shape(const Mat& a) { return "(" + std::to_string(a.rows()) + ", " + std::to_string(a.cols()) + ")"; }

Mat insert_zero_columns(const Mat& J, int at, int k) {
  Mat out = Mat::Zero(J.rows(), J.cols() + k);
  out.leftCols(at) = J.leftCols(at);
  out.rightCols(J.cols() - at) = J.rightCols(J.cols() - at);
  return out;
}

Mat columns(const Mat& A, const std::vector<int>& idx) {
  Mat out(A.rows(), Eigen::Index(idx.size()));
  for (std::size_t j = 0; j < idx.size(); ++j) out.col(Eigen::Index(j)) = A.col(idx[j]);
  return out;
}

Vec entries(const Vec& x, const std::vector<int>& idx) {
  Vec out(Eigen::Index(idx.size()));
  for (std::size_t j = 0; j < idx.size(); ++j) out(Eigen::Index(j)) = x(idx[j]);
  return out;
}

void put(double* row, int at, const double* a, Eigen::Index n, double scale = 1.0) {
  for (Eigen::Index j = 0; j < n; ++j) row[at + j] = a[j] * scale;
}

void put(double* row, int at, const Vec3& v, double scale = 1.0) { put(row, at, v.data(), 3, scale); }

}  // namespace

Stepper::Stepper(Arm arm, Plan plan, std::shared_ptr<const RcmModel> rcm, std::shared_ptr<const FeatureSet> features,
                 std::shared_ptr<const Law> law)
    : arm_(std::move(arm)),
      plan_(std::move(plan)),
      rcm_(std::move(rcm)),
      features_(std::move(features)),
      law_(std::move(law)),
      layout_(plan_.nq + plan_.nb, features_->size()) {
  const Plan& p = plan_;
  if (arm_.nq() != p.nq) throw std::invalid_argument("engine: the plan's nq is not the arm's");
  if (p.nb != 0 && p.nb != 2) throw std::invalid_argument("engine: a bending section has 2 angles");
  if (rcm_->extra_variables() != p.nx) throw std::invalid_argument("engine: the plan's nx is not the RCM model's");
  const Eigen::Index n_u = p.nq + p.nb + p.nx;
  for (const Vec* v : {&p.u_min, &p.u_max, &p.udot_max, &p.W_u, &p.q_mid})
    if (v->size() != n_u) throw std::invalid_argument("engine: a plan vector over u does not have n_u entries");
  const int nf = features_->size();
  for (const Vec* v : {&p.K_s, &p.W_s, &p.s_star, &p.s_step})
    if (v->size() != nf) throw std::invalid_argument("engine: a plan vector over the features does not have n_f entries");
  if (p.W_rcm.size() != rcm_->rows()) throw std::invalid_argument("engine: W_rcm does not have N_rcm entries");
  if (p.corners.rows() != TRACE_VERTICES || p.corners.cols() != 3)
    throw std::invalid_argument("engine: the target has 4 corners (4 x 3)");
  for (int a : p.active)
    if (a < 0 || a >= n_u) throw std::invalid_argument("engine: an active variable's index is out of range");
  if (p.latency < 0) throw std::invalid_argument("engine: latency must be >= 0 steps");
  line_.resize(std::size_t(p.latency) + 1);
}

void Stepper::reset() { kept_ = slot_ = 0; }

std::pair<Vec, Mat> Stepper::delayed(const Vec& s, const Mat& J_s) {
  const int size = int(line_.size());
  line_[std::size_t(slot_)] = {s, J_s};
  slot_ = (slot_ + 1) % size;
  kept_ = std::min(kept_ + 1, size);
  const int old = ((slot_ - kept_) % size + size) % size;
  return line_[std::size_t(old)];
}

const StepResult& Stepper::step(const Vec& u, double t, const Vec3& p_tar, const Mat& noise, const Vec& s_prev,
                                double* row, long k) {
  const Plan& p = plan_;
  const int nq = p.nq, nb = p.nb, nx = p.nx, n_u = nq + nb + nx, nf = features_->size();
  StepResult& r = r_;
  r.fault.clear();
  r.note.clear();
  r.status = SolveStatus::ok;
  r.behind = r.visible = false;
  r.finite = true;
  r.sigma_max = r.lam_geo = NaN;
  if (u.size() != n_u) throw std::invalid_argument("engine: the state u does not have n_u entries");
  const auto t0 = Clock::now();
  // kinematics: the shaft's frames, then the camera's (the bending section's tip, if any)
  arm_.kinematics(u.head(nq), pose_);
  rigid_scope(pose_, p.L_rod, r.scope);
  if (nb) bent_camera(bending_pose(p.L_bend, u(nq), u(nq + 1)), r.scope);
  r.phase_ns[0] = ns_since(t0);
  // the RCM model's terms, over the joints and its extra variables (no bending columns)
  RcmInput in{&r.scope, nx ? u(nq + nb) : 0.0, p.p_tro};
  r.terms = rcm_->terms(in);
  const int n_rcm = rcm_->rows();
  if (r.terms.J.rows() != n_rcm || r.terms.J.cols() != nq + nx || r.terms.v.size() != n_rcm) {
    r.fault = "the RCM model's terms returned J " + shape(r.terms.J) + " and v (" + std::to_string(r.terms.v.size()) +
              ",); expected J (" + std::to_string(n_rcm) + ", " + std::to_string(nq + nx) + ") and v (" +
              std::to_string(n_rcm) + ",)";
    return r;
  }
  if (nb) r.terms.J = insert_zero_columns(r.terms.J, nq, nb);
  r.phase_ns[1] = ns_since(t0);
  // the target, the camera's view and the features
  r.p_tar = p.path.kind == PathKind::python ? p_tar : path_position(p.path, t);
  r.verts = p.corners.rowwise() + r.p_tar.transpose();
  View view = look(r.verts, r.scope.p_c, r.scope.R_c, p.camera);
  r.Xc = std::move(view.Xc);
  r.uv = std::move(view.uv);
  r.behind = view.behind;
  r.visible = view.visible;
  r.s_des = t >= p.step_time ? p.s_step : p.s_star;
  if (r.behind) {
    if (k > 0) record_pose(row, k, t, u);
    return r;
  }
  r.uv_meas = noise.size() ? Mat(r.uv + noise) : r.uv;
  FeatureValues fv = features_->features(FeatureInput{r.Xc, r.uv_meas, s_prev, r.scope.cJ});
  if (fv.s.size() != nf || fv.J_s.rows() != nf || fv.J_s.cols() != 6 || fv.J_t.rows() != nf ||
      fv.J_t.cols() != nq + nb) {
    r.fault = "the feature set returned s (" + std::to_string(fv.s.size()) + ",), J_s " + shape(fv.J_s) + ", J_t " +
              shape(fv.J_t) + "; expected (" + std::to_string(nf) + ",), (" + std::to_string(nf) + ", 6), (" +
              std::to_string(nf) + ", " + std::to_string(nq + nb) + ")";
    return r;
  }
  r.s = std::move(fv.s);
  Vec s_ctrl = r.s;
  r.J_s = std::move(fv.J_s);
  r.J_t = std::move(fv.J_t);
  if (p.latency) {  // the controller sees the features (and their J_s) of L steps ago
    auto old = delayed(r.s, r.J_s);
    s_ctrl = std::move(old.first);
    r.J_s = std::move(old.second);
    r.J_t = r.J_s * r.scope.cJ;
  }
  if (nx) r.J_t = insert_zero_columns(r.J_t, nq + nb, nx);
  // the box: max(-udot_max, (u_min - u)/dt) <= u_dot <= min(udot_max, (u_max - u)/dt); s_dot = -K_s (s - s*)
  r.lb.resize(n_u);
  r.ub.resize(n_u);
  for (int i = 0; i < n_u; ++i) {
    const double hi = std::min(p.udot_max(i), (p.u_max(i) - u(i)) / p.dt);
    r.lb(i) = std::min(std::max(-p.udot_max(i), (p.u_min(i) - u(i)) / p.dt), hi);
    r.ub(i) = hi;
  }
  r.sdot = -(p.K_s.array() * (s_ctrl - r.s_des).array()).matrix();
  r.phase_ns[2] = ns_since(t0);
  // the posture task's u_pref = K_p (q_mid - q) on the arm's joints, and the law
  r.u_pref = Vec::Zero(n_u);
  if (p.posture_gain != 0.0)
    for (int i = 0; i < nq; ++i) r.u_pref(i) = p.posture_gain * (p.q_mid(i) - u(i));
  // the law's problem, in the stepper's own record (assigned in place: no allocation once sized)
  const bool all = int(p.active.size()) == n_u;
  Problem& pr = problem_;
  if (all) {
    pr.J_t = r.J_t;
    pr.J_rcm = r.terms.J;
    pr.lb = r.lb;
    pr.ub = r.ub;
    pr.W_u = p.W_u;
    pr.u_pref = r.u_pref;
  } else {
    pr.J_t = columns(r.J_t, p.active);
    pr.J_rcm = columns(r.terms.J, p.active);
    pr.lb = entries(r.lb, p.active);
    pr.ub = entries(r.ub, p.active);
    pr.W_u = entries(p.W_u, p.active);
    pr.u_pref = entries(r.u_pref, p.active);
  }
  pr.sdot = r.sdot;
  pr.v_rcm = r.terms.v;
  pr.W_s = p.W_s;
  pr.W_rcm = p.W_rcm;
  pr.J_s = r.J_s;
  pr.bJ = r.scope.bJ;
  pr.L_rod = p.L_rod;
  pr.lambda = r.terms.lambda;
  pr.rcm_inequality = rcm_->inequality();
  const auto t_law = Clock::now();
  LawResult lr = law_->solve(pr);
  r.solve_us = ns_since(t_law) * 1e-3;
  r.phase_ns[3] = ns_since(t0);
  if (lr.u_dot.size() != Eigen::Index(p.active.size())) {
    r.fault = "the law returned u_dot (" + std::to_string(lr.u_dot.size()) + ",); expected (" +
              std::to_string(p.active.size()) + ",)";
    return r;
  }
  take(std::move(lr));
  r.corrections = 0;
  if (rcm_->corrections() && r.u_dot.allFinite()) {
    correct(u);
    r.solve_us = ns_since(t_law) * 1e-3;
    r.phase_ns[3] = ns_since(t0);
  }
  // sigma of [J_t; J_rcm] as the law saw them
  stacked_.resize(pr.J_t.rows() + pr.J_rcm.rows(), pr.J_t.cols());
  stacked_ << pr.J_t, pr.J_rcm;
  const Vec sv = singular_values(stacked_);
  r.sigma_max = sv.size() ? sv(0) : NaN;
  r.finite = r.u_dot.allFinite() && r.s.allFinite();
  if (k > 0) {
    record_pose(row, k, t, u);
    record_command(row, sv);
  }
  return r;
}

void Stepper::take(LawResult&& lr) {
  const Plan& p = plan_;
  StepResult& r = r_;
  r.status = lr.status;
  r.note = std::move(lr.note);
  if (int(p.active.size()) == n_u()) {
    r.u_dot = std::move(lr.u_dot);
  } else {
    r.u_dot = Vec::Zero(n_u());
    for (std::size_t i = 0; i < p.active.size(); ++i) r.u_dot(p.active[i]) = lr.u_dot(Eigen::Index(i));
  }
}

// The margins m one step on, m(u + dt u_dot), from the kinematics. Where one falls below the floor
// min(0, m(u) - dt v) (what the rows promise, and never outside), the step solves the one-step
// constraint m(u + dt u_dot) >= floor by sequential linearisation: the law again with
// v' = (m(u) - floor + 1.01 min(e, 0)) / dt, e = m(u + dt u_dot) - (m(u) - dt J u_dot) the linearisation's
// error at the last command [m] (as real-time iteration schemes do; Diehl et al. 2005), aimed 1 % of e
// inside so that the passes end inside rather than converge onto the floor from outside. The command
// kept is the one whose worst margin against the floor is largest; a pass whose law fails ends them. If it
// still falls short, it is scaled back by halving (at most 10 times) until the margins one step on hold.
void Stepper::correct(const Vec& u) {
  const Plan& p = plan_;
  StepResult& r = r_;
  const int nq = p.nq, nb = p.nb, nx = p.nx;
  const Vec m_now = rcm_->margins(RcmInput{&r.scope, nx ? u(nq + nb) : 0.0, p.p_tro});
  if (m_now.size() != r.terms.v.size()) return;
  const Vec floor = (m_now - p.dt * r.terms.v).cwiseMin(0.0);
  auto margins_after = [&](const Vec& u_dot) {
    const Vec u_next = u + p.dt * u_dot;
    arm_.kinematics(u_next.head(nq), next_pose_);
    rigid_scope(next_pose_, p.L_rod, next_scope_);
    return rcm_->margins(RcmInput{&next_scope_, nx ? u_next(nq + nb) : 0.0, p.p_tro});
  };
  Vec m_next = margins_after(r.u_dot);
  double worst = (m_next - floor).minCoeff();
  if (worst >= 0.0) return;
  Vec u_dot = r.u_dot;  // the command the next linearisation error is measured at
  for (int pass = 0; pass < rcm_->corrections(); ++pass) {
    const Vec e = m_next - (m_now - p.dt * (r.terms.J * u_dot));
    problem_.v_rcm = (m_now - floor + (1.0 + CORRECTION_MARGIN) * e.cwiseMin(0.0)) / p.dt;
    LawResult lr = law_->solve(problem_);
    if (lr.status == SolveStatus::failed || lr.u_dot.size() != Eigen::Index(p.active.size()) || !lr.u_dot.allFinite())
      return;
    const Vec kept = r.u_dot;
    const SolveStatus kept_status = r.status;
    std::string kept_note = r.note;
    take(std::move(lr));
    u_dot = r.u_dot;
    m_next = margins_after(u_dot);
    const double w = (m_next - floor).minCoeff();
    ++r.corrections;
    if (w > worst) {
      worst = w;
    } else {  // no better than the best so far: keep that one
      r.u_dot = kept;
      r.status = kept_status;
      r.note = std::move(kept_note);
    }
    if (worst >= 0.0) return;
  }
  // still short after the passes (the law could not meet the tightened rows): the best command scaled back,
  // alpha = 1/2, 1/4, ... (alpha u_dot keeps the box and the rows; the motion's second order shrinks as alpha^2)
  const Vec best = r.u_dot;
  for (int j = 1; j <= CORRECTION_BACKTRACKS; ++j) {
    const double alpha = std::ldexp(1.0, -j);
    if ((margins_after(alpha * best) - floor).minCoeff() >= 0.0) {
      r.u_dot = alpha * best;
      r.note += (r.note.empty() ? "" : "; ") + std::string("command scaled by ") + std::to_string(alpha) +
                " to keep the RCM model's bound one step on";
      return;
    }
  }
}

void Stepper::record_pose(double* row, long k, double t, const Vec& u) {
  const TraceLayout& L = layout_;
  const ScopeState& s = r_.scope;
  const Vec3& p_tro = plan_.p_tro_true;
  row[L.k] = double(k);
  row[L.t] = t;
  put(row, L.q, u.data(), L.nt);
  row[L.lam] = r_.terms.lambda;
  put(row, L.sd, r_.s_des.data(), L.nf);
  put(row, L.pb, s.p_b, M_TO_MM);
  put(row, L.pe, s.p_e, M_TO_MM);
  put(row, L.pc, s.p_c, M_TO_MM);
  put(row, L.Rc, s.R_c.data(), 9);
  put(row, L.ptro, p_tro, M_TO_MM);
  put(row, L.prcm, r_.terms.p_rcm, M_TO_MM);
  const Vec3 e = p_tro - r_.terms.p_rcm;
  put(row, L.ercm, e, M_TO_MM);
  put(row, L.ercm_r, Vec3(s.R.transpose() * e), M_TO_MM);
  r_.lam_geo = shaft_lambda(p_tro, s.p_b, s.p_e);
  row[L.d_pivot] = segment_distance(p_tro, s.p_b, s.p_e, r_.lam_geo) * M_TO_MM;
  put(row, L.ptar, r_.p_tar, M_TO_MM);
  put(row, L.verts, r_.verts.data(), r_.verts.size(), M_TO_MM);
}

void Stepper::record_command(double* row, const Vec& sv) {
  const TraceLayout& L = layout_;
  put(row, L.dq, r_.u_dot.data(), L.nt);
  if (r_.u_dot.size() > L.nt) row[L.dlam] = r_.u_dot(L.nt);
  put(row, L.s, r_.s.data(), L.nf);
  put(row, L.img, r_.uv_meas.data(), r_.uv_meas.size());
  row[L.visible] = r_.visible ? 1.0 : 0.0;
  row[L.solver_ok] = r_.status == SolveStatus::ok ? 1.0 : 0.0;
  row[L.solve_us] = r_.solve_us;
  row[L.sigma_min] = sv.size() ? sv(sv.size() - 1) : NaN;
}

}  // namespace rcmbench
