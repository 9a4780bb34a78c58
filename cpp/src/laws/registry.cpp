#include <stdexcept>

#include "rcmbench/laws.hpp"

namespace rcmbench {

std::unique_ptr<Law> make_law(const std::string& name) {
  if (name == "pi1") return std::make_unique<StackedPseudoinverse>();
  if (name == "pi2") return std::make_unique<NullSpacePseudoinverse>();
  if (name == "qp1") return std::make_unique<TaskQp>(false, "QP 1");
  if (name == "qp2") return std::make_unique<TaskQp>(true, "QP 2");
  if (name == "qp3") return std::make_unique<HierarchicalQp>();
  if (name == "ik") return std::make_unique<RcmInverseKinematics>();
  throw std::invalid_argument("engine: unknown controller '" + name + "'; bundled: pi1, pi2, qp1, qp2, qp3, ik");
}

}  // namespace rcmbench
