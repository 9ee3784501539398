// TOML schema of a global search (kind = "search"): monotonic basin hopping
// (thesis sec. 3.9.2, Algorithm 1) over the departure and arrival dates of a
// heliocentric rendezvous with variable times (sec. 3.9.1). Same strict reader and
// error style as config.hpp: unknown keys, missing keys, wrong types and impossible
// values are ConfigError (exit status 2 in the CLI).
//
// All dates are TDB ("YYYY-MM-DD[Thh:mm[:ss]]", strings or TOML local dates).
#pragma once

#include "spiral/ddp/options.hpp"
#include "spiral/io/config.hpp"
#include "spiral/astro/ephemeris.hpp"
#include "spiral/kinds/rendezvous/rendezvous_tv.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace spiral::problems {

struct SearchWindowConfig {
  std::string departure_min_text, departure_max_text;  // as written
  Epoch departure_min, departure_max;                  // TDB
  double tof_min_days = 0.0, tof_max_days = 0.0;
};

// The shared [initial_guess] keys (throttle, yaw_deg, pitch_deg, file: a solution JSON
// with controls, multipliers and dates), and the dates of the first solve; with `file`
// they default to the file's dates. (revolutions is the rendezvous schema's alone.)
struct SearchGuessConfig : InitialGuessConfig {
  std::optional<std::string> departure_epoch_text;
  std::optional<Epoch> departure;
  std::optional<double> tof_days;
};

struct SearchOptionsConfig {
  std::uint64_t seed = 0;
  int max_hops = -1;                      // -1: unlimited (absent)
  double minutes = 0.0;                   // 0: unlimited (absent)
  int max_hops_without_improvement = -1;  // -1: disabled (absent)
  std::string distribution = "pareto";    // pareto | cauchy | uniform
  double pareto_alpha = 1.5;
  std::vector<double> step_days = {30.0, 30.0};  // per time variable [t0, tf]
  double rho_time_hop = 0.2;
  double synodic_period_days = 0.0;       // given, or computed from the bodies
  bool synodic_period_given = false;
  bool time_hop_together = true;          // t0 and tf shift together (keeps the TOF)
  int concurrency = 1;                    // K solves at once
  bool concurrency_given = false;
  int threads_per_solve = 1;              // OpenMP threads of one solve
  int restart_after_failures = 0;         // 0: off
  // Islands (mpirun -np N spiral search): every migration_every_hops hops an island
  // sends its feasible incumbent to the next rank (ring) or to every other
  // (broadcast-best); each takes a received one when it is better than its own.
  int migration_every_hops = 10;          // [1, 1e6]
  std::string migration = "ring";         // ring | broadcast-best
  std::string archive = "spiral.db";      // relative to the working directory
  double status_seconds = 5.0;           // (0, 86400]
  // Verified results held in memory while the archive is busy or full.
  int archive_queue = 1000;              // [1, 1e6]
  // How long the archive may refuse every write before the search gives up (exit 4).
  double archive_retry_minutes = 30.0;   // (0, 10080]
};

struct SearchConfig {
  std::string source;  // path (or source name)
  std::string text;    // file contents, kept for provenance
  std::string kind = "search";
  std::string name;
  SpacecraftConfig spacecraft;
  int stages = 40;
  int steps_per_stage = 1;
  double mu_sun_km3s2 = 1.32712440018e11;
  SearchWindowConfig window;
  std::string departure_body, arrival_body;
  SearchGuessConfig initial_guess;
  ddp::Options solver;  // [solver], validated; threads = search.threads_per_solve
  SearchOptionsConfig search;
};

SearchConfig parse_search_config(const ConfigDocument& doc);
SearchConfig parse_search_config(std::string_view text, std::string source_name);
SearchConfig load_search_config(const std::string& path);

// The variable-time problem of a search config: reference epoch (t = 0) is the start
// of the departure window; t0 in [departure_min, departure_max], tf in
// [departure_min + tof_min, departure_max + tof_max].
VariableTimeSpec make_variable_time_spec(const SearchConfig& cfg);

}  // namespace spiral::problems
