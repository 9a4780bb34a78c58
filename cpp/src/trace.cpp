#include "rcmbench/trace.hpp"

#include <cmath>

namespace rcmbench {

TraceLayout::TraceLayout(int nt_, int nf_) : nt(nt_), nf(nf_) {
  int at = 0;
  auto take = [&at](int width) {
    const int start = at;
    at += width;
    return start;
  };
  k = take(1), t = take(1), q = take(nt), dq = take(nt), lam = take(1), dlam = take(1), s = take(nf), sd = take(nf);
  pb = take(3), pe = take(3), pc = take(3), Rc = take(9), ptro = take(3), prcm = take(3), ercm = take(3);
  ercm_r = take(3), d_pivot = take(1), ptar = take(3), verts = take(3 * TRACE_VERTICES), img = take(2 * TRACE_VERTICES);
  visible = take(1), solver_ok = take(1), solve_us = take(1), sigma_min = take(1);
  width = at;
}

std::vector<std::string> trace_columns(int nt, int nf) {
  std::vector<std::string> c{"k", "t"};
  const char* xyz[3] = {"x", "y", "z"};
  for (int i = 1; i <= nt; ++i) c.push_back("q" + std::to_string(i));
  for (int i = 1; i <= nt; ++i) c.push_back("dq" + std::to_string(i));
  c.push_back("lam");
  c.push_back("dlam");
  for (int i = 1; i <= nf; ++i) c.push_back("s" + std::to_string(i));
  for (int i = 1; i <= nf; ++i) c.push_back("sd" + std::to_string(i));
  for (const char* p : {"pb", "pe", "pc"})
    for (const char* a : xyz) c.push_back(std::string(p) + "_" + a);
  for (int i = 1; i <= 3; ++i)
    for (int j = 1; j <= 3; ++j) c.push_back("Rc_" + std::to_string(i) + std::to_string(j));
  for (const char* p : {"ptro", "prcm", "ercm"})
    for (const char* a : xyz) c.push_back(std::string(p) + "_" + a);
  for (const char* a : {"ercm_rx", "ercm_ry", "ercm_rz", "d_pivot"}) c.push_back(a);
  for (const char* a : xyz) c.push_back(std::string("ptar_") + a);
  for (int n = 1; n <= TRACE_VERTICES; ++n)
    for (const char* a : xyz) c.push_back("v" + std::to_string(n) + "_" + a);
  for (int n = 1; n <= TRACE_VERTICES; ++n)
    for (const char* a : {"u", "v"}) c.push_back("img" + std::to_string(n) + "_" + a);
  for (const char* a : {"visible", "solver_ok", "solve_us", "sigma_min"}) c.push_back(a);
  return c;
}

double shaft_lambda(const Vec3& p, const Vec3& p_b, const Vec3& p_e) {
  const Vec3 a = p_e - p_b;
  return a.dot(p - p_b) / a.dot(a);
}

double segment_distance(const Vec3& p, const Vec3& p_b, const Vec3& p_e, double lam_geo) {
  if (lam_geo < 0.0) return (p - p_b).norm();
  if (lam_geo > 1.0) return (p - p_e).norm();
  const Vec3 z = (p_e - p_b).normalized();
  return (p - p_b).cross(z).norm();
}

}  // namespace rcmbench
