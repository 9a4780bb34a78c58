// A record's arrays for a Python part, in one new float64 array, back to back (row-major): one allocation
// and one conversion to numpy per call instead of one of each per array (nanobind's copy of an Eigen
// result goes through numpy.array and ndarray.copy: ~2 us an array, 12 arrays for a law). Python takes
// views of it (rcmbench.sim.engine_parts.Unpacked); each call's array is new, so a part that keeps or
// changes its arguments touches only its own step's copy.
#pragma once

#include <nanobind/ndarray.h>

#include <algorithm>
#include <initializer_list>

#include "bindings.hpp"
#include "rcmbench/types.hpp"

namespace rcmbench {

struct PackedField {
  const double* data;
  Eigen::Index rows, cols;
  bool vector;  // shape (rows,) rather than (rows, cols)
};

// an Eigen vector, or a row-major matrix (the engine's Mat, Mat3)
template <class T>
PackedField field(const T& a) {
  return {a.data(), a.rows(), a.cols(), bool(T::IsVectorAtCompileTime)};
}

using Flat = nb::ndarray<nb::numpy, double, nb::ndim<1>>;

// the fields' entries in one new array
inline Flat packed(std::initializer_list<PackedField> fields) {
  std::size_t n = 0;
  for (const PackedField& f : fields) n += std::size_t(f.rows * f.cols);
  double* buf = new double[n ? n : 1];
  std::size_t at = 0;
  for (const PackedField& f : fields) {
    std::copy(f.data, f.data + f.rows * f.cols, buf + at);
    at += std::size_t(f.rows * f.cols);
  }
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  return Flat(buf, {n}, owner);
}

// where each field lies in packed()'s array: [(offset, shape)]
inline nb::list layout(std::initializer_list<PackedField> fields) {
  nb::list out;
  std::size_t at = 0;
  for (const PackedField& f : fields) {
    const std::size_t r = std::size_t(f.rows), c = std::size_t(f.cols);
    out.append(nb::make_tuple(at, f.vector ? nb::make_tuple(r * c) : nb::make_tuple(r, c)));
    at += r * c;
  }
  return out;
}

}  // namespace rcmbench
