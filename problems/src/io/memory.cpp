#include "spiral/io/memory.hpp"

#include "spiral/io/config.hpp"

#include <spiral/ddp/solver.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <string>
#include <utility>

#include <fmt/format.h>
#include <sys/resource.h>
#include <unistd.h>

namespace spiral::problems {

namespace {

// A number of bytes in a cgroup file ("max" and absurd values: none).
double cgroup_limit(const char* file) {
  std::ifstream in(file);
  std::string text;
  if (!(in >> text) || text == "max") return 0.0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  return end != text.c_str() && v > 0.0 && v < 1e18 ? v : 0.0;
}

// Physical memory, or less when this process may use less: the memory
// cgroup's limit (v2 or v1) or RLIMIT_AS.
std::pair<double, std::string> available_memory_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES);
  const long page = ::sysconf(_SC_PAGESIZE);
  double bytes = pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page) : 0.0;
  std::string what = "physical memory";
  for (const char* f : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"})
    if (const double c = cgroup_limit(f); c > 0.0 && (bytes == 0.0 || c < bytes)) {
      bytes = c;
      what = "the memory cgroup's limit";
    }
  rlimit rl{};
  if (::getrlimit(RLIMIT_AS, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY &&
      (bytes == 0.0 || static_cast<double>(rl.rlim_cur) < bytes)) {
    bytes = static_cast<double>(rl.rlim_cur);
    what = "the address-space limit (ulimit -v)";
  }
  return {bytes, what};
}

}  // namespace

std::string format_bytes(double bytes) {
  static const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  int i = 0;
  while (bytes >= 1024.0 && i < 6) {
    bytes /= 1024.0;
    ++i;
  }
  return fmt::format("{:.1f} {}", bytes, units[i]);
}

MemoryLimit memory_limit() {
  const auto [physical, what] = available_memory_bytes();
  const char* env = std::getenv("SPIRAL_MEMORY_LIMIT");
  if (!env || !*env) {
    MemoryLimit m;
    m.bytes = static_cast<std::uint64_t>(kDefaultMemoryFraction * physical);
    m.origin = fmt::format("{:g}% of the {} of {}; set SPIRAL_MEMORY_LIMIT to change it",
                           100.0 * kDefaultMemoryFraction, format_bytes(physical), what);
    return m;
  }
  const std::string text = env;
  auto bad = [&]() -> MemoryLimit {
    throw ConfigError("SPIRAL_MEMORY_LIMIT", text,
                      "expected bytes with an optional K, M, G or T suffix (e.g. 4G), or a percentage of "
                      "physical memory (e.g. 80%)");
  };
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || !std::isfinite(v) || v <= 0.0) return bad();
  const std::string suffix = end;
  double bytes = 0.0;
  if (suffix == "%") {  // of the memory this process may use
    if (v > 100.0) return bad();
    bytes = v / 100.0 * physical;
  } else {
    double scale = 1.0;
    if (suffix.empty() || suffix == "B") scale = 1.0;
    else if (suffix == "K" || suffix == "KiB") scale = 1024.0;
    else if (suffix == "M" || suffix == "MiB") scale = 1024.0 * 1024.0;
    else if (suffix == "G" || suffix == "GiB") scale = 1024.0 * 1024.0 * 1024.0;
    else if (suffix == "T" || suffix == "TiB") scale = 1024.0 * 1024.0 * 1024.0 * 1024.0;
    else return bad();
    bytes = v * scale;
  }
  MemoryLimit m;
  m.bytes = bytes >= 1.8e19 ? std::numeric_limits<std::uint64_t>::max() : static_cast<std::uint64_t>(bytes);
  m.origin = "SPIRAL_MEMORY_LIMIT = " + text;
  return m;
}

void require_solver_memory(const ddp::Problem& problem, std::uint64_t copies, const std::string& key,
                           const std::string& value) {
  const MemoryLimit limit = memory_limit();
  // In doubles: stages x per-stage bytes x copies must not wrap around.
  const double need = static_cast<double>(ddp::Solver::storage_bytes(problem)) * static_cast<double>(copies);
  if (need <= static_cast<double>(limit.bytes)) return;
  throw ConfigError(key, value,
                    fmt::format("the DDP solver would need {}{} for its per-stage storage, above the memory limit "
                                "of {} ({})",
                                format_bytes(need), copies > 1 ? fmt::format(" ({} solves at once)", copies) : "",
                                format_bytes(static_cast<double>(limit.bytes)), limit.origin));
}

}  // namespace spiral::problems
