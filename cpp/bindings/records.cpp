// The named records the parts exchange (fields in SI units; features in theirs).
#include <nanobind/eigen/dense.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>

#include "bindings.hpp"
#include "packed.hpp"
#include "rcmbench/feature_set.hpp"
#include "rcmbench/law.hpp"
#include "rcmbench/rcm_model.hpp"

using namespace rcmbench;

void bind_records(nb::module_& m) {
  nb::class_<ScopeState>(m, "ScopeState", "The shaft and the camera at one step (SI, in {s}; twists [omega; v])")
      .def(nb::init<>())
      .def_rw("R", &ScopeState::R)
      .def_rw("p_b", &ScopeState::p_b)
      .def_rw("p_e", &ScopeState::p_e)
      .def_rw("p_c", &ScopeState::p_c)
      .def_rw("R_c", &ScopeState::R_c)
      .def_rw("bJ", &ScopeState::bJ)
      .def_rw("eJ", &ScopeState::eJ)
      .def_rw("cJ", &ScopeState::cJ)
      .def_rw("L_rod", &ScopeState::L_rod);
  nb::class_<RcmInput>(m, "RcmInput", "What an RCM model reads: the shaft, lambda_3, the believed trocar [m]")
      .def_prop_ro("scope", [](const RcmInput& in) -> const ScopeState& { return *in.scope; }, nb::rv_policy::reference_internal)
      .def_ro("lambda3", &RcmInput::lambda3)
      .def_ro("p_tro", &RcmInput::p_tro)
      .def("packed", [](const RcmInput& in) {
             const ScopeState& s = *in.scope;
             return packed({field(s.p_b), field(s.p_e), field(s.R), field(s.bJ), field(s.eJ), field(in.p_tro)});
           }, "p_b, p_e, R, bJ_b, eJ_e, p_tro (a Python terms function's arrays) in one new array (layout())")
      .def("layout", [](const RcmInput& in) {
             const ScopeState& s = *in.scope;
             return layout({field(s.p_b), field(s.p_e), field(s.R), field(s.bJ), field(s.eJ), field(in.p_tro)});
           }, "[(offset, shape)] of packed()'s fields");
  nb::class_<RcmTerms>(m, "RcmTerms", "J (N_rcm x N_u), v (N_rcm) [m/s], p_rcm [m], lambda")
      .def(nb::init<>())
      .def("__init__", [](RcmTerms* t, Mat J, Vec v, Vec3 p_rcm, double lam) { new (t) RcmTerms{std::move(J), std::move(v), p_rcm, lam}; },
           nb::arg("J"), nb::arg("v"), nb::arg("p_rcm"), nb::arg("lam"))
      .def_rw("J", &RcmTerms::J)
      .def_rw("v", &RcmTerms::v)
      .def_rw("p_rcm", &RcmTerms::p_rcm)
      .def_rw("lam", &RcmTerms::lambda);
  nb::enum_<VfiForm>(m, "VfiForm", "The VFI's rows: polygon (on the lateral offset) or squared (on its square)")
      .value("polygon", VfiForm::polygon)
      .value("squared", VfiForm::squared);
  nb::class_<RcmOptions>(m, "RcmOptions", "The [rcm] fields a bundled model reads (SI)")
      .def(nb::init<>())
      .def_rw("gain", &RcmOptions::gain)
      .def_rw("closed_loop", &RcmOptions::closed_loop)
      .def_rw("n_rcm", &RcmOptions::n_rcm)
      .def_rw("plane_rcm", &RcmOptions::plane_rcm)
      .def_rw("const_lambda", &RcmOptions::const_lambda)
      .def_rw("r_max", &RcmOptions::r_max)
      .def_rw("eta", &RcmOptions::eta)
      .def_rw("lambda_min", &RcmOptions::lambda_min)
      .def_rw("lambda_max", &RcmOptions::lambda_max)
      .def_rw("form", &RcmOptions::form)
      .def_rw("sides", &RcmOptions::sides);
  nb::class_<FeatureInput>(m, "FeatureInput", "Vertices in {c} [m], their measured pixels [px], last features, cJ_c")
      .def_ro("Xc", &FeatureInput::Xc)
      .def_ro("uv", &FeatureInput::uv)
      .def_ro("s_prev", &FeatureInput::s_prev)
      .def_ro("cJ", &FeatureInput::cJ)
      .def("packed", [](const FeatureInput& in) { return packed({field(in.Xc), field(in.uv), field(in.s_prev), field(in.cJ)}); },
           "Xc, uv, s_prev, cJ_c (a Python features function's arrays) in one new array (layout())")
      .def("layout", [](const FeatureInput& in) { return layout({field(in.Xc), field(in.uv), field(in.s_prev), field(in.cJ)}); },
           "[(offset, shape)] of packed()'s fields");
  nb::class_<FeatureValues>(m, "FeatureValues", "s, J_s (n_f x 6), J_t = J_s cJ_c")
      .def(nb::init<>())
      .def("__init__", [](FeatureValues* f, Vec s, Mat J_s, Mat J_t) { new (f) FeatureValues{std::move(s), std::move(J_s), std::move(J_t)}; },
           nb::arg("s"), nb::arg("J_s"), nb::arg("J_t"))
      .def_rw("s", &FeatureValues::s)
      .def_rw("J_s", &FeatureValues::J_s)
      .def_rw("J_t", &FeatureValues::J_t);
  nb::class_<PolygonOptions>(m, "PolygonOptions", "The bundled polygon feature sets' numbers")
      .def(nb::init<>())
      .def_rw("z_star", &PolygonOptions::z_star)
      .def_rw("a_star", &PolygonOptions::a_star)
      .def_rw("depth_code", &PolygonOptions::depth_code)
      .def_rw("depth_scale", &PolygonOptions::depth_scale)
      .def_rw("fx", &PolygonOptions::fx)
      .def_rw("fy", &PolygonOptions::fy)
      .def_rw("cx", &PolygonOptions::cx)
      .def_rw("cy", &PolygonOptions::cy);
  nb::class_<Problem>(m, "Problem", "One step's control problem (rows of J_t in feature units/s, of J_rcm in m/s)")
      .def(nb::init<>())
      .def_rw("J_t", &Problem::J_t)
      .def_rw("J_rcm", &Problem::J_rcm)
      .def_rw("sdot", &Problem::sdot)
      .def_rw("v_rcm", &Problem::v_rcm)
      .def_rw("lb", &Problem::lb)
      .def_rw("ub", &Problem::ub)
      .def_rw("W_u", &Problem::W_u)
      .def_rw("W_s", &Problem::W_s)
      .def_rw("W_rcm", &Problem::W_rcm)
      .def_rw("J_s", &Problem::J_s)
      .def_rw("bJ", &Problem::bJ)
      .def_rw("L_rod", &Problem::L_rod)
      .def_rw("lam", &Problem::lambda)
      .def_rw("u_pref", &Problem::u_pref)
      .def_rw("rcm_inequality", &Problem::rcm_inequality)
      .def("packed", [](const Problem& p) {
             return packed({field(p.J_t), field(p.J_rcm), field(p.sdot), field(p.v_rcm), field(p.lb), field(p.ub),
                            field(p.W_u), field(p.W_s), field(p.W_rcm), field(p.J_s), field(p.bJ), field(p.u_pref)});
           }, "J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ, u_pref (a Python law's arrays) in one new array")
      .def("layout", [](const Problem& p) {
             return layout({field(p.J_t), field(p.J_rcm), field(p.sdot), field(p.v_rcm), field(p.lb), field(p.ub),
                            field(p.W_u), field(p.W_s), field(p.W_rcm), field(p.J_s), field(p.bJ), field(p.u_pref)});
           }, "[(offset, shape)] of packed()'s fields");
  nb::enum_<SolveStatus>(m, "SolveStatus")
      .value("ok", SolveStatus::ok)
      .value("fallback", SolveStatus::fallback)
      .value("failed", SolveStatus::failed);
  nb::class_<LawResult>(m, "LawResult", "u_dot, a status and a note")
      .def(nb::init<>())
      .def("__init__", [](LawResult* r, Vec u, SolveStatus s, std::string note) { new (r) LawResult{std::move(u), s, std::move(note)}; },
           nb::arg("u_dot"), nb::arg("status") = SolveStatus::ok, nb::arg("note") = "")
      .def_rw("u_dot", &LawResult::u_dot)
      .def_rw("status", &LawResult::status)
      .def_rw("note", &LawResult::note);
}
