// The `spiral` program: wires configs, problems and the DDP solver together.
//   spiral solve CONFIG [--stages N] [--initial-guess FILE.json] [--output FILE.json] [--quiet]
//   spiral verify FILE.json [--rtol R] [--max-position-km D] [--max-velocity-mms V] [--max-psi P]
//   spiral search CONFIG [--minutes M] [--hops N] [--seed S] [--archive FILE] [--resume] [--quiet] [--hop-log FILE] [--shard i/N]
//   spiral archive best|list|show ID|export ID [-o FILE] [--archive FILE] [filters]
//   spiral archive merge A.db B.db ... -o ALL.db
//   spiral archive pareto [--archive FILE] [filters] [-o FRONT.json]
//   spiral export FILE.json --format oem|csv [-o FILE] [--per-stage N] [--rtol R]
// Exit codes: 0 success, 1 the run finished but failed its goal (no convergence,
// verification miss too large), 2 bad input (config, arguments, files, paths, sizes beyond
// the memory limit), 3 internal error, 4 `search` could not write its archive (busy or full
// beyond search.archive_retry_minutes), 128 + signal for a search stopped by SIGINT/TERM/HUP.
#include "kinds.hpp"
#include "search.hpp"

#include <spiral/archive/archive.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/io/config.hpp>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

namespace sp = spiral::problems;
namespace dd = spiral::ddp;

namespace {

constexpr int kExitFailed = 1;
constexpr int kExitBadInput = 2;
constexpr int kExitInternal = 3;

struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The config is read once; its [problem] kind chooses the registry entry (kinds.cpp).
int run_solve(const std::string& config_path, const spiral::tool::SolveArgs& args) {
  const sp::ConfigDocument doc = sp::load_config_document(config_path);
  return spiral::tool::kind_of_config(doc).solve(doc, args);
}

// The solution's "format" chooses the registry entry.
int run_verify(const std::string& path, std::optional<double> rtol_opt, double max_km, double max_mms,
               double max_psi) {
  const auto j = sp::read_json_file(path);
  const spiral::tool::ProblemKind& kind = spiral::tool::kind_of_solution(j);
  const double rtol = rtol_opt.value_or(kind.default_verify_rtol);
  if (!(rtol > 0 && rtol < 1e-3)) throw BadInput(fmt::format("--rtol = {}: must be in (0, 1e-3)", rtol));
  for (auto [name, v] : {std::pair{"--max-position-km", max_km}, {"--max-velocity-mms", max_mms}, {"--max-psi", max_psi}})
    if (!(v > 0 && std::isfinite(v))) throw BadInput(fmt::format("{} = {}: must be a positive finite number", name, v));
  return kind.verify(j, path, {rtol, max_km, max_mms, max_psi});
}

struct ExportArgs {
  std::string path, format, output;  // output "": standard output
  int per_stage = 1;
  double rtol = 1e-12;
};

// `spiral export`: the solution's kind builds the table of states, the format writes it.
// Every argument is checked before anything is written; a file is written whole or not
// at all (temporary file, then rename).
int run_export(const ExportArgs& a) {
  const sp::ExportFormat* format = sp::find_export_format(a.format);
  if (!format)
    throw BadInput(fmt::format("--format = {}: unknown format (known: {})", a.format, sp::known_export_formats()));
  if (a.per_stage < 1 || a.per_stage > 10000)
    throw BadInput(fmt::format("--per-stage = {}: must be in 1-10000", a.per_stage));
  if (!(a.rtol > 0 && a.rtol < 1e-3)) throw BadInput(fmt::format("--rtol = {}: must be in (0, 1e-3)", a.rtol));
  const auto j = sp::read_json_file(a.path);
  const spiral::tool::ProblemKind& kind = spiral::tool::kind_of_solution(j);
  sp::StateTable table;
  try {
    table = kind.states(j, a.path, a.per_stage, a.rtol);
  } catch (const sp::ReintegrationFailure& e) {
    fmt::print(stderr, "spiral: {}\n", e.what());
    return kExitFailed;
  }
  char created[32];
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  std::strftime(created, sizeof created, "%Y-%m-%dT%H:%M:%S", &utc);
  std::ostringstream text;
  format->write(text, table, created);
  if (a.output.empty() || a.output == "-") {
    std::cout << text.str() << std::flush;
    return 0;
  }
  const std::string tmp = a.output + ".tmp";
  {
    std::ofstream os(tmp, std::ios::binary);
    if (os) os << text.str();
    if (!os || !os.flush()) {
      std::remove(tmp.c_str());
      throw BadInput(fmt::format("--output = {}: cannot write {}", a.output, tmp));
    }
  }
  if (std::rename(tmp.c_str(), a.output.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw BadInput(fmt::format("--output = {}: cannot rename {} to it", a.output, tmp));
  }
  fmt::print(stderr, "{} rows ({}) -> {}\n", table.rows.size(), format->name, a.output);
  return 0;
}

}  // namespace

// libgomp reads OMP_WAIT_POLICY once, when it is loaded, before main. Its
// default spins at every barrier: on a busy machine the Earth-Mars solve took
// 0.45-0.81 s on two threads instead of 0.14-0.21 s with PASSIVE (measured
// beside a build). Unless the user chose a policy, run again with PASSIVE.
void reexec_with_passive_openmp(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  if (setenv("OMP_WAIT_POLICY", "PASSIVE", 1) != 0) return;
  execv("/proc/self/exe", argv);  // returns only on failure: then carry on as we are
}

int main(int argc, char** argv) {
  reexec_with_passive_openmp(argv);
  CLI::App app{"Spiral: low-thrust trajectory optimization by differential dynamic programming"};
  app.require_subcommand(1);

  auto* solve = app.add_subcommand("solve", "Run one DDP solve of a config and write the solution as JSON");
  std::string config_path, guess_path, output_path = "solution.json";
  std::optional<int> stages;
  bool quiet = false;
  solve->add_option("config", config_path, "TOML config")->required();
  solve->add_option("--stages", stages, "Override the number of stages (many-revolution configs: per revolution)");
  solve->add_option("--initial-guess", guess_path, "Start from the controls and multipliers of a JSON solution");
  solve->add_option("--output,-o", output_path, "Solution file to write (default solution.json)");
  solve->add_flag("--quiet,-q", quiet, "No iteration table");

  auto* verify = app.add_subcommand("verify", "Re-propagate a solution with an adaptive integrator");
  std::string verify_path;
  std::optional<double> rtol;
  double max_km = sp::kVerifyMaxPositionKm, max_mms = sp::kVerifyMaxVelocityMms, max_psi = 1e-7;
  verify->add_option("solution", verify_path, "JSON solution")->required();
  verify->add_option("--rtol", rtol, "Relative tolerance (default 1e-12; 1e-11 for many-revolution solutions)");
  verify->add_option("--max-psi", max_psi, "Many-revolution and CRTBP solutions: feasibility limit on the true ||psi|| (default 1e-7)");
  verify->add_option("--max-position-km", max_km, "Feasibility limit on the position miss (default 10 km)");
  verify->add_option("--max-velocity-mms", max_mms, "Feasibility limit on the velocity miss (default 1 mm/s)");

  auto* search = app.add_subcommand(
      "search", "Monotonic basin hopping over departure and arrival dates (a many-revolution config: over N_rev; a "
                "CRTBP config: over its controls)");
  spiral::tool::SearchArgs sargs;
  search->add_option("config", sargs.config, "TOML config: kind = \"search\", or a manyrev or crtbp config with [search]")
      ->required();
  search->add_option("--minutes", sargs.minutes, "Wall-time limit in minutes (overrides search.minutes)");
  search->add_option("--hops", sargs.hops, "Number of hops (overrides search.max_hops)");
  search->add_option("--seed", sargs.seed, "Random seed (overrides search.seed)");
  search->add_option("--archive", sargs.archive, "Archive file (overrides search.archive)");
  search->add_flag("--resume", sargs.resume, "Start from the archive's best solution");
  search->add_flag("--quiet,-q", sargs.quiet, "No progress lines");
  search->add_option("--hop-log", sargs.hop_log, "Append one JSON line per hop to this file");
  search->add_option("--shard", sargs.shard,
                     "i/N: search the i-th of N equal parts of the departure window, with seed + i - 1");

  auto* arch = app.add_subcommand("archive", "Query a search archive");
  spiral::tool::ArchiveArgs aargs;
  arch->require_subcommand(1);
  auto add_common = [&](CLI::App* c) {
    c->add_option("--archive", aargs.archive, "Archive file (default spiral.db)");
  };
  auto add_filters = [&](CLI::App* c) {
    c->add_option("--run", aargs.run, "Only solutions of this run id");
    c->add_option("--departure-from", aargs.departure_from, "Earliest departure (ISO date, TDB)");
    c->add_option("--departure-to", aargs.departure_to, "Latest departure (ISO date, TDB)");
    c->add_option("--tof-min", aargs.tof_min, "Shortest time of flight, days");
    c->add_option("--tof-max", aargs.tof_max, "Longest time of flight, days");
    c->add_option("--min-mass", aargs.min_mass, "Lowest final mass, kg");
    c->add_option("--limit", aargs.limit, "At most this many rows");
  };
  auto* a_best = arch->add_subcommand("best", "The best solution (highest final mass) matching the filters");
  auto* a_list = arch->add_subcommand("list", "Solutions matching the filters, best first");
  auto* a_show = arch->add_subcommand("show", "One solution's record and run");
  auto* a_export = arch->add_subcommand("export", "Write a solution's JSON (for spiral verify / solve --initial-guess)");
  for (auto* c : {a_best, a_list, a_show, a_export}) add_common(c);
  add_filters(a_best);
  add_filters(a_list);
  a_show->add_option("id", aargs.id, "Solution id")->required();
  a_export->add_option("id", aargs.id, "Solution id")->required();
  a_export->add_option("--output,-o", aargs.output, "File to write (default: standard output)");
  auto* a_pareto = arch->add_subcommand(
      "pareto", "The non-dominated solutions in final mass against time of flight (a revolution search's front)");
  add_common(a_pareto);
  add_filters(a_pareto);
  a_pareto->add_option("--output,-o", aargs.output, "Also write the front as a JSON array to this file");
  auto* a_merge = arch->add_subcommand("merge", "Merge archives into one (runs deduplicated, provenance kept)");
  a_merge->add_option("sources", aargs.sources, "Archives to merge")->required();
  a_merge->add_option("--output,-o", aargs.output, "The merged archive (created, or added to)")->required();

  auto* exp = app.add_subcommand("export", "Write a solution in a format other tools read (CCSDS OEM, CSV)");
  ExportArgs eargs;
  std::string format_help = "Format: ";
  for (const auto& f : sp::export_formats()) format_help += fmt::format("{} ({}); ", f.name, f.description);
  exp->add_option("solution", eargs.path, "JSON solution")->required();
  exp->add_option("--format,-f", eargs.format, format_help)->required();
  exp->add_option("--output,-o", eargs.output, "File to write (default: standard output)");
  exp->add_option("--per-stage", eargs.per_stage,
                  "Rows per stage: 1 (default) the solution's stage boundaries; N > 1 re-integrated, N per stage");
  exp->add_option("--rtol", eargs.rtol, "Relative tolerance of the re-integration (default 1e-12)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitBadInput;
  }
  try {
    if (*solve) return run_solve(config_path, {stages, guess_path, output_path, quiet});
    if (*verify) return run_verify(verify_path, rtol, max_km, max_mms, max_psi);
    if (*search) return spiral::tool::run_search(sargs);
    if (*exp) return run_export(eargs);
    if (*arch) {
      for (auto* c : {a_best, a_list, a_show, a_export, a_merge, a_pareto})
        if (*c) aargs.action = c->get_name();
      return spiral::tool::run_archive(aargs);
    }
  } catch (const spiral::tool::ToolArchiveUnwritable& e) {
    fmt::print(stderr, "spiral: {}\n", e.what());
    return spiral::tool::kExitArchiveUnwritable;
  } catch (const spiral::tool::ToolBadInput& e) {
    fmt::print(stderr, "spiral: {}\n", e.what());
    return kExitBadInput;
  } catch (const spiral::archive::ArchiveError& e) {
    using K = spiral::archive::ArchiveError::Kind;
    const K k = e.kind();
    const bool bad = k == K::not_an_archive || k == K::incompatible_version || k == K::not_found ||
                     k == K::already_exists || k == K::read_only;
    fmt::print(stderr, "spiral: archive error: {}\n", e.what());
    return bad ? kExitBadInput : kExitInternal;
  } catch (const sp::ConfigError& e) {
    fmt::print(stderr, "spiral: {}\n", e.what());
    return kExitBadInput;
  } catch (const sp::SolutionError& e) {
    fmt::print(stderr, "spiral: {}\n", e.what());
    return kExitBadInput;
  } catch (const sp::EphemerisError& e) {
    fmt::print(stderr, "spiral: {}\n", e.what());
    return kExitBadInput;
  } catch (const BadInput& e) {
    fmt::print(stderr, "spiral: {}\n", e.what());
    return kExitBadInput;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "spiral: internal error: out of memory (std::bad_alloc); the memory limit "
                       "(SPIRAL_MEMORY_LIMIT, default half of physical memory) leaves room for what it does not count\n");
    return kExitInternal;
  } catch (const std::exception& e) {
    fmt::print(stderr, "spiral: internal error: {}\n", e.what());
    return kExitInternal;
  }
  return kExitInternal;
}
