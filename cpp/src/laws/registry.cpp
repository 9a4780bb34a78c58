#include "rcmbench/laws.hpp"

namespace rcmbench {

template <class L>
static std::unique_ptr<Law> make() {
  return std::make_unique<L>();
}

const Registry<Law>& laws() {
  static const Registry<Law> r("controller", {{"pi1", make<StackedPseudoinverse>},
                                              {"pi2", make<NullSpacePseudoinverse>},
                                              {"qp1", [] { return std::unique_ptr<Law>(new TaskQp(false, "QP 1")); }},
                                              {"qp2", [] { return std::unique_ptr<Law>(new TaskQp(true, "QP 2")); }},
                                              {"qp3", make<HierarchicalQp>},
                                              {"ik", make<RcmInverseKinematics>}});
  return r;
}

}  // namespace rcmbench
