// libFuzzer target: the solution-JSON readers, fed the input as the contents of a
// solution file, through the entry points of `spiral verify` and of an initial guess
// (`spiral solve --initial-guess`, [initial_guess] file):
//   rendezvous ("spiral-solution"): verify_solution (rtol 1e-12, the default of
//     spiral verify), spec_from_json, the problem, require_solver_memory, guess_from_json;
//   many-revolution ("spiral-manyrev-solution"): verify_manyrev_solution in both
//     domains (rtol 1e-11, the default), manyrev_spec_from_json, the problem,
//     require_solver_memory, manyrev_guess_from_json.
// The JSON is parsed by parse_json_text, as read_json_file does.
// Bad input must end in SolutionError or ConfigError (the memory limit), which the
// program reports as bad input (exit status 2). Any other exception, a crash or a
// sanitizer report is a finding; the target aborts so that libFuzzer keeps it.
//
// Build and run: README.md, "Sanitizers and fuzzing".
#include <spiral/ddp/solver.hpp>
#include <spiral/io/config.hpp>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <string_view>

namespace sp = spiral::problems;
using nlohmann::json;

namespace {

const std::string kSource = "fuzz.json";

template <class F>
void expect_clean(const char* what, F&& f) {
  try {
    f();
  } catch (const sp::SolutionError&) {
  } catch (const sp::ReintegrationFailure&) {  // NOT FEASIBLE, a documented outcome
  } catch (const sp::ConfigError&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_solution: %s: unexpected exception (exit status 3 in spiral): %s\n", what, e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "fuzz_solution: %s: unexpected non-std exception\n", what);
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  setenv("SPIRAL_MEMORY_LIMIT", "1G", 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  json j;
  bool parsed = false;
  expect_clean("parse_json_text", [&] {
    j = sp::parse_json_text(std::string_view(reinterpret_cast<const char*>(data), size), kSource);
    parsed = true;
  });
  if (!parsed) return 0;
  if (sp::is_manyrev_solution(j)) {
    expect_clean("verify_manyrev_solution (anomaly)",
                 [&] { sp::verify_manyrev_solution(j, kSource, 1e-11, sp::VerifyDomain::anomaly); });
    expect_clean("verify_manyrev_solution (time)",
                 [&] { sp::verify_manyrev_solution(j, kSource, 1e-11, sp::VerifyDomain::time); });
    expect_clean("manyrev_guess_from_json", [&] {
      const sp::ManyRevProblem problem(sp::manyrev_spec_from_json(j, kSource));
      sp::require_solver_memory(problem, 1, "stages", std::to_string(problem.stages()));
      sp::manyrev_guess_from_json(j, kSource, problem);
    });
  } else {
    expect_clean("verify_solution", [&] { sp::verify_solution(j, kSource, 1e-12); });
    expect_clean("guess_from_json", [&] {
      const sp::RendezvousProblem problem(sp::spec_from_json(j, kSource));
      sp::require_solver_memory(problem, 1, "stages", std::to_string(problem.spec().stages));
      sp::guess_from_json(j, kSource, problem);
    });
  }
  return 0;
}
