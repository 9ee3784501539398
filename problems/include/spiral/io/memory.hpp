// The memory a problem may ask of the DDP solver, checked before anything of
// that size is allocated, so that a stage count that cannot fit is refused
// as bad input (exit 2, naming the key and the value) instead of ending in
// std::bad_alloc or the OOM killer.
//
// The limit is SPIRAL_MEMORY_LIMIT when set: bytes with an optional K, M, G
// or T suffix (powers of 1024), or a percentage such as "80%" of the memory
// this process may use (physical memory, or the memory cgroup's limit or
// RLIMIT_AS when smaller). By default it is kDefaultMemoryFraction of that.
// It bounds the solver's per-stage storage only; the trajectories and the
// rest take roughly another fifth (README, "Memory").
#pragma once

#include <spiral/ddp/problem.hpp>

#include <cstdint>
#include <string>

namespace spiral::problems {

inline constexpr double kDefaultMemoryFraction = 0.5;

struct MemoryLimit {
  std::uint64_t bytes = 0;
  std::string origin;  // "half of the 7.6 GiB of physical memory", "SPIRAL_MEMORY_LIMIT = 2G"
};
// ConfigError (key SPIRAL_MEMORY_LIMIT) when the variable is malformed.
[[nodiscard]] MemoryLimit memory_limit();

// "1.5 GiB", "640.0 KiB".
[[nodiscard]] std::string format_bytes(double bytes);

// Refuses `copies` solves of `problem` at once (ddp::Solver::storage_bytes,
// which allocates nothing) when they exceed memory_limit(): a ConfigError
// on `key` = `value` saying how much they need and what the limit is.
void require_solver_memory(const ddp::Problem& problem, std::uint64_t copies, const std::string& key,
                           const std::string& value);

}  // namespace spiral::problems
