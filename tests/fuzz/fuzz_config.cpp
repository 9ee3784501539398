// libFuzzer target: the strict TOML config reader, fed the input as the text of a
// config file, through the same entry points `spiral solve` and `spiral search` use
// to parse and validate a config, up to the memory check before the solve:
//   kind = "rendezvous": parse_rendezvous_config, make_rendezvous_spec (and
//     make_min_time_spec for objective = "time"), the problem, require_solver_memory;
//   kind = "search": parse_search_config, make_variable_time_spec, the problem,
//     require_solver_memory for search.concurrency solves at once;
//   kind = "manyrev": parse_manyrev_config, ManyRevProblem, require_solver_memory.
// Every kind's reader is called on every input, whatever its [problem] kind says.
// Bad input must end in one of the exceptions the program reports as bad input (exit
// status 2): ConfigError, EphemerisError, SolutionError. Any other exception, a crash
// or a sanitizer report is a finding; the target aborts so that libFuzzer keeps it.
//
// Build and run: README.md, "Sanitizers and fuzzing".
#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/config.hpp>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>
#include <spiral/kinds/rendezvous/search_config.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <optional>
#include <string>
#include <string_view>

namespace sp = spiral::problems;

namespace {

const std::string kSource = "fuzz.toml";

template <class F>
void expect_clean(const char* what, F&& f) {
  try {
    f();
  } catch (const sp::ConfigError&) {
  } catch (const sp::EphemerisError&) {
  } catch (const sp::SolutionError&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_config: %s: unexpected exception (exit status 3 in spiral): %s\n", what, e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "fuzz_config: %s: unexpected non-std exception\n", what);
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // A fixed limit, whatever the machine: stage counts beyond it must be refused.
  setenv("SPIRAL_MEMORY_LIMIT", "1G", 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);

  expect_clean("rendezvous", [&] {
    const sp::RendezvousConfig cfg = sp::parse_rendezvous_config(text, kSource);
    const sp::RendezvousSpec spec = sp::make_rendezvous_spec(cfg);
    const sp::RendezvousProblem problem(spec);
    sp::require_solver_memory(problem, 1, "transfer.stages", std::to_string(spec.stages));
    if (cfg.transfer.objective == "time") {
      const sp::VariableTimeRendezvousProblem min_time(sp::make_min_time_spec(cfg));
      sp::require_solver_memory(min_time, 1, "transfer.stages", std::to_string(spec.stages));
    }
  });

  expect_clean("search", [&] {
    const sp::SearchConfig cfg = sp::parse_search_config(text, kSource);
    const sp::VariableTimeSpec spec = sp::make_variable_time_spec(cfg);
    const sp::VariableTimeRendezvousProblem problem(spec);
    sp::require_solver_memory(problem, static_cast<std::uint64_t>(cfg.search.concurrency), "transfer.stages",
                              std::to_string(cfg.stages));
  });

  expect_clean("manyrev", [&] {
    const sp::ManyRevConfig cfg = sp::parse_manyrev_config(text, kSource);
    const sp::ManyRevProblem problem(cfg.spec);
    sp::require_solver_memory(problem, 1, "transfer.stages_per_revolution",
                              std::to_string(cfg.spec.stages_per_revolution));
  });
  return 0;
}
