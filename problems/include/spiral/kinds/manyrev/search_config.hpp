// [search] of a many-revolution config (kind = "manyrev"): `spiral search` then hops in
// the number of revolutions N_rev (the thesis' future work, sec. 5.3.3, Fig. 5.7), and the
// archive's non-dominated optima trace propellant against time of flight
// (`spiral archive pareto`). tools/spiral/manyrev_search.cpp runs it.
#pragma once

#include <cstdint>
#include <string>

#include "spiral/io/search_stops.hpp"

namespace spiral::problems {

class ConfigReader;
struct ManyRevSpec;

struct ManyRevSearchOptions : SearchStops {  // seed and the stops (search_stops.hpp)
  // N_rev in [revolutions_min, revolutions_max] on the grid revolutions_min + k
  // revolution_step; the config's transfer.revolutions is the first solve's, on the grid.
  double revolutions_min = 0.0, revolutions_max = 0.0;
  double revolution_step = 1.0;
  // Scale of a hop's random step in revolutions (rounded to the grid, at least one step).
  double step_revolutions = 10.0;
  std::string distribution = "pareto";  // pareto | cauchy | uniform
  double pareto_alpha = 1.5;
  std::string archive = "spiral.db";
  double status_seconds = 5.0;
};

// Reads [search] (`t`) for the transfer `s` (its revolutions and stages per revolution);
// ConfigError naming the key and the value for an unknown key or an impossible value.
ManyRevSearchOptions read_manyrev_search(const ConfigReader& t, const ManyRevSpec& s);

}  // namespace spiral::problems
