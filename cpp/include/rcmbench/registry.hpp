// The bundled parts of one kind by name: one table serves the factory, the list of names the bindings
// give Python, and the refusal of an unknown name.
#pragma once

#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace rcmbench {

template <class Part, class... Args>
class Registry {
 public:
  using Make = std::function<std::unique_ptr<Part>(const Args&...)>;

  Registry(std::string what, std::vector<std::pair<std::string, Make>> entries)
      : what_(std::move(what)), entries_(std::move(entries)) {}

  // the part called name, made from args; std::invalid_argument naming the bundled ones otherwise
  std::unique_ptr<Part> make(const std::string& name, const Args&... args) const {
    for (const auto& e : entries_)
      if (e.first == name) return e.second(args...);
    std::string list;
    for (const auto& e : entries_) list += (list.empty() ? "" : ", ") + e.first;
    throw std::invalid_argument("engine: unknown " + what_ + " '" + name + "'; bundled: " + list);
  }

  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& e : entries_) out.push_back(e.first);
    return out;
  }

 private:
  std::string what_;
  std::vector<std::pair<std::string, Make>> entries_;
};

}  // namespace rcmbench
