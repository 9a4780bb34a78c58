// The three part interfaces, subclassable from Python (trampolines, as crocoddyl and pinocchio do),
// and the bundled parts by name.
#include <nanobind/eigen/dense.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>
#include <nanobind/trampoline.h>

#include "bindings.hpp"
#include "rcmbench/feature_set.hpp"
#include "rcmbench/law.hpp"
#include "rcmbench/linalg.hpp"
#include "rcmbench/qp.hpp"
#include "rcmbench/rcm_model.hpp"
#include "rcmbench/rcm_models.hpp"

using namespace rcmbench;

namespace {

struct PyRcmModel : RcmModel {
  NB_TRAMPOLINE(RcmModel, 6);
  RcmTerms terms(const RcmInput& in) const override { NB_OVERRIDE_PURE(terms, in); }
  int rows() const override { NB_OVERRIDE_PURE(rows); }
  int extra_variables() const override { NB_OVERRIDE(extra_variables); }
  bool inequality() const override { NB_OVERRIDE(inequality); }
  int corrections() const override { NB_OVERRIDE(corrections); }
  Vec margins(const RcmInput& in) const override { NB_OVERRIDE(margins, in); }
};

struct PyFeatureSet : FeatureSet {
  NB_TRAMPOLINE(FeatureSet, 2);
  FeatureValues features(const FeatureInput& in) const override { NB_OVERRIDE_PURE(features, in); }
  int size() const override { NB_OVERRIDE_PURE(size); }
};

struct PyLaw : Law {
  NB_TRAMPOLINE(Law, 1);
  LawResult solve(const Problem& p) const override { NB_OVERRIDE_PURE(solve, p); }
};

}  // namespace

void bind_parts(nb::module_& m) {
  nb::class_<RcmModel, PyRcmModel>(m, "RcmModel", "An RCM formulation: rows J u_dot = v (or <= v) each step")
      .def(nb::init<>())
      .def("terms", &RcmModel::terms, nb::arg("inp"))
      .def("rows", &RcmModel::rows)
      .def("extra_variables", &RcmModel::extra_variables)
      .def("inequality", &RcmModel::inequality)
      .def("corrections", &RcmModel::corrections, "passes at most of the step's corrections (0: none)")
      .def("margins", &RcmModel::margins, nb::arg("inp"), "an inequality model's margins m >= 0 [m] per row");
  nb::class_<FeatureSet, PyFeatureSet>(m, "FeatureSet", "Visual features of the target's vertices, with J_s and J_t")
      .def(nb::init<>())
      .def("features", &FeatureSet::features, nb::arg("inp"))
      .def("size", &FeatureSet::size);
  nb::class_<Law, PyLaw>(m, "Law", "A controller law: Problem -> LawResult")
      .def(nb::init<>())
      .def("solve", &Law::solve, nb::arg("problem"));
  m.def("rcm_model", [](const std::string& name, const RcmOptions& o) { return std::shared_ptr<RcmModel>(rcm_models().make(name, o)); },
        nb::arg("name"), nb::arg("options"), "A bundled RCM model by name (rcm_model_names())");
  m.def("feature_set", [](const std::string& name, const PolygonOptions& o) { return std::shared_ptr<FeatureSet>(feature_sets().make(name, o)); },
        nb::arg("name"), nb::arg("options"), "A bundled feature set by name (feature_set_names())");
  m.def("law", [](const std::string& name) { return std::shared_ptr<Law>(laws().make(name)); }, nb::arg("name"),
        "A bundled law by controller name (law_names())");
  m.def("solve_qp", [](const Mat& H2, const Vec& f, const Mat& A, const Vec& upper, const Vec& lower, int m_eq) {
        QpSolution r = solve_qp(H2, f, A, upper, lower, m_eq);
        return std::make_pair(r.x, r.exitflag);
      }, nb::arg("H2"), nb::arg("f"), nb::arg("A"), nb::arg("upper"), nb::arg("lower"), nb::arg("m_eq"),
      "daqp_quadprog on min 1/2 x'H2 x + f'x (the engine's QP solve): (x, exitflag); x NaN unless optimal");
  m.def("singular_values", &singular_values, nb::arg("A"),
        "the engine's singular values of A, largest first (the trace's sigma_min, the runs' sigma_max)");
  m.attr("VFI_CORRECTIONS") = VectorFieldInequality::CORRECTIONS;  // the polygon VFI's passes at most per step
  m.def("rcm_model_names", [] { return rcm_models().names(); });
  m.def("feature_set_names", [] { return feature_sets().names(); });
  m.def("law_names", [] { return laws().names(); });
}
