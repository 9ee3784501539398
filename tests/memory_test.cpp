// The memory limit of problems/memory.hpp: its default, SPIRAL_MEMORY_LIMIT,
// and refusals that name the key and value before anything is allocated.
#include <catch2/catch.hpp>

#include <spiral/ddp/solver.hpp>
#include <spiral/io/config.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>

#include <cstdlib>
#include <string>

namespace sp = spiral::problems;

namespace {

// Sets SPIRAL_MEMORY_LIMIT for one scope.
struct LimitEnv {
  explicit LimitEnv(const char* v) {
    if (v) ::setenv("SPIRAL_MEMORY_LIMIT", v, 1);
    else ::unsetenv("SPIRAL_MEMORY_LIMIT");
  }
  ~LimitEnv() { ::unsetenv("SPIRAL_MEMORY_LIMIT"); }
};

sp::VariableTimeRendezvousProblem problem_with(int stages) {
  sp::VariableTimeSpec s;
  s.stages = stages;
  s.reference = sp::parse_epoch("2007-01-01", "TDB");
  s.t0_min = s.reference;
  s.t0_max = s.reference.plus_days(100.0);
  s.tf_min = s.reference.plus_days(150.0);
  s.tf_max = s.reference.plus_days(700.0);
  return sp::VariableTimeRendezvousProblem(s);
}

}  // namespace

TEST_CASE("memory limit: default fraction, bytes, suffixes and percentages", "[memory]") {
  {
    const LimitEnv e(nullptr);
    const auto m = sp::memory_limit();
    CHECK(m.bytes > 0);
    CHECK(m.origin.find("SPIRAL_MEMORY_LIMIT") != std::string::npos);
  }
  {
    const LimitEnv e("3G");
    CHECK(sp::memory_limit().bytes == 3ULL << 30);
  }
  {
    const LimitEnv e("512");
    CHECK(sp::memory_limit().bytes == 512);
  }
  {
    const LimitEnv e("100%");
    const auto all = sp::memory_limit().bytes;
    const LimitEnv e2("50%");
    CHECK(sp::memory_limit().bytes == Approx(all / 2.0).epsilon(1e-9));
  }
  for (const char* bad : {"lots", "-1G", "0", "2X", "150%", "nan", "1e400"}) {
    INFO(bad);
    const LimitEnv e(bad);
    try {
      (void)sp::memory_limit();
      FAIL("accepted");
    } catch (const sp::ConfigError& err) {
      CHECK(err.key == "SPIRAL_MEMORY_LIMIT");
      CHECK(err.value == bad);
    }
  }
  CHECK(sp::format_bytes(1536.0) == "1.5 KiB");
  CHECK(sp::format_bytes(3.0 * (1ULL << 30)) == "3.0 GiB");
}

TEST_CASE("memory limit: solver storage beyond it is refused, naming the key and value", "[memory]") {
  const auto small = problem_with(40);
  const auto huge = problem_with(1'000'000);
  const double per = static_cast<double>(spiral::ddp::Solver::storage_bytes(small)) / 40.0;
  CHECK(per > 1000.0);
  const LimitEnv e("1G");
  CHECK_NOTHROW(sp::require_solver_memory(small, 2, "transfer.stages", "40"));
  try {
    sp::require_solver_memory(huge, 2, "transfer.stages", "1000000");
    FAIL("accepted");
  } catch (const sp::ConfigError& err) {
    CHECK(err.key == "transfer.stages");
    CHECK(err.value == "1000000");
    CHECK(err.reason.find("2 solves at once") != std::string::npos);
    CHECK(err.reason.find("SPIRAL_MEMORY_LIMIT = 1G") != std::string::npos);
  }
  // Copies multiply: a count that fits once does not fit a thousand times.
  const auto mid = problem_with(10'000);
  CHECK_NOTHROW(sp::require_solver_memory(mid, 1, "transfer.stages", "10000"));
  CHECK_THROWS_AS(sp::require_solver_memory(mid, 1000, "transfer.stages", "10000"), sp::ConfigError);
}
