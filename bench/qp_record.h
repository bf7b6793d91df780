// Recorded QPs: the file qp_bench --record writes and qp_replay reads.
//
// Binary, native byte order (a file made and read on the same machine): the 8 bytes
// "TCQPREC1", then per QP: int32 n, int32 m (inequality rows; no equalities), then doubles,
// column-major: H (n x n), f (n), G (m x n), w (m), x (n, the solution the controller got).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <utility>
#include <vector>

#include "tcmpc/qp/qp.h"

namespace tcmpc::bench {

inline constexpr char kRecordMagic[8] = {'T', 'C', 'Q', 'P', 'R', 'E', 'C', '1'};

struct RecordedQp {
  qp::Problem problem{};
  Eigen::VectorXd x{};  // the recorded solution
};

namespace detail {
inline bool writeDoubles(std::FILE* f, const double* p, Eigen::Index count) {
  return std::fwrite(p, sizeof(double), static_cast<size_t>(count), f) ==
         static_cast<size_t>(count);
}
inline bool readDoubles(std::FILE* f, double* p, Eigen::Index count) {
  return std::fread(p, sizeof(double), static_cast<size_t>(count), f) ==
         static_cast<size_t>(count);
}
}  // namespace detail

/// Appends one QP (without equalities) and its solution; writes the magic first when the
/// file is empty. False on a write error.
inline bool writeRecordedQp(std::FILE* f, const qp::Problem& p, const Eigen::VectorXd& x) {
  if (std::ftell(f) == 0 && std::fwrite(kRecordMagic, 1, 8, f) != 8) return false;
  const std::int32_t nm[2] = {static_cast<std::int32_t>(p.H.rows()),
                              static_cast<std::int32_t>(p.G.rows())};
  return std::fwrite(nm, sizeof(nm), 1, f) == 1 && p.A.rows() == 0 &&
         detail::writeDoubles(f, p.H.data(), p.H.size()) &&
         detail::writeDoubles(f, p.f.data(), p.f.size()) &&
         detail::writeDoubles(f, p.G.data(), p.G.size()) &&
         detail::writeDoubles(f, p.w.data(), p.w.size()) &&
         detail::writeDoubles(f, x.data(), x.size());
}

/// Reads a whole file. False (with *error set) if it is missing, not a record file, or cut.
inline bool readRecordedQps(const char* path, std::vector<RecordedQp>* out, const char** error) {
  std::FILE* f = std::fopen(path, "rb");
  if (f == nullptr) {
    *error = "cannot open the file";
    return false;
  }
  char magic[8];
  if (std::fread(magic, 1, 8, f) != 8 || std::memcmp(magic, kRecordMagic, 8) != 0) {
    std::fclose(f);
    *error = "not a qp_bench --record file (bad magic)";
    return false;
  }
  std::int32_t nm[2];
  bool ok = true;
  while (std::fread(nm, sizeof(nm), 1, f) == 1) {
    if (nm[0] < 1 || nm[0] > 10000 || nm[1] < 0 || nm[1] > 100000) {
      ok = false;
      break;
    }
    RecordedQp r;
    r.problem.H.resize(nm[0], nm[0]);
    r.problem.f.resize(nm[0]);
    r.problem.G.resize(nm[1], nm[0]);
    r.problem.w.resize(nm[1]);
    r.problem.A.resize(0, nm[0]);
    r.problem.b.resize(0);
    r.x.resize(nm[0]);
    ok = detail::readDoubles(f, r.problem.H.data(), r.problem.H.size()) &&
         detail::readDoubles(f, r.problem.f.data(), r.problem.f.size()) &&
         detail::readDoubles(f, r.problem.G.data(), r.problem.G.size()) &&
         detail::readDoubles(f, r.problem.w.data(), r.problem.w.size()) &&
         detail::readDoubles(f, r.x.data(), r.x.size());
    if (!ok) break;
    out->push_back(std::move(r));
  }
  ok = ok && std::feof(f);
  std::fclose(f);
  if (!ok) *error = "truncated or corrupt record";
  return ok;
}

}  // namespace tcmpc::bench
