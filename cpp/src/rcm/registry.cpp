#include <stdexcept>

#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

std::unique_ptr<RcmModel> make_rcm_model(const std::string& name, const RcmOptions& o) {
  if (name == "rcm1") return std::make_unique<TangentPlane>(o);
  if (name == "rcm2") return std::make_unique<ShaftProjection>(o);
  if (name == "rcm3") return std::make_unique<VirtualJoint>(o);
  if (name == "vfi") return std::make_unique<VectorFieldInequality>(o);
  if (name == "none") return std::make_unique<FreeCamera>(o);
  throw std::invalid_argument("engine: unknown RCM model '" + name + "'; bundled: rcm1, rcm2, rcm3, vfi, none");
}

}  // namespace rcmbench
