// [search] of a CRTBP config (kind = "crtbp", one phase or several): `spiral search` then
// hops over the transfer's controls (thesis sec. 3.9.2, Algorithm 1, with every stage's
// controls in every phase as the decision vector), each hop re-solved from the incumbent
// (its multipliers, durations, target phase and later phases' initial states), and archives every
// feasible optimum. Why: a CRTBP transfer has many local optima close together (DADDy's
// Lyapunov case: 997.33-997.49 kg from cold starts that differ only in their settings),
// and a cold start lands on one of them (CHANGELOG.md). tools/spiral/crtbp_search.cpp
// runs it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "spiral/io/search_stops.hpp"

namespace spiral::problems {

class ConfigReader;

struct CrtbpSearchOptions : SearchStops {  // seed and the stops (search_stops.hpp)
  // Scale of a hop's random step on every control, in the trust region's units
  // (solver.control_scaling, eq. 7.7-7.8): a control with scaling d takes steps of
  // step / d (the RSW and synodic angles pi times the throttle's).
  double step = 0.05;
  std::string distribution = "uniform";  // pareto | cauchy | uniform
  double pareto_alpha = 1.5;
  std::string archive = "spiral.db";
  // Solves at once (MBH's concurrency, each hop from the incumbent when it starts, in a
  // TBB task arena); 1, the default, is one solve at a time, which a seed reproduces.
  int concurrency = 1;
};

// Reads [search] (`t`); ConfigError naming the key and the value for an unknown key or an
// impossible value.
CrtbpSearchOptions read_crtbp_search(const ConfigReader& t);
// The config's [search] (`root` the whole config), or none without one.
std::optional<CrtbpSearchOptions> read_optional_crtbp_search(const ConfigReader& root);

}  // namespace spiral::problems
