// The part of a [search] table every one-process search reads alike (the revolution
// search's, manyrev/search_config.hpp; the CRTBP controls', crtbp/search_config.hpp):
// seed, and at least one of max_hops, minutes and max_hops_without_improvement.
#pragma once

#include <cstdint>

namespace spiral::problems {

class ConfigReader;

struct SearchStops {
  std::uint64_t seed = 0;
  int max_hops = -1;                      // -1: unlimited (absent)
  double minutes = 0.0;                   // 0: unlimited (absent)
  int max_hops_without_improvement = -1;  // -1: disabled (absent)
};

// ConfigError naming the key and the value for an impossible value, and naming max_hops
// when none of the three stops is given.
SearchStops read_search_stops(const ConfigReader& t);

}  // namespace spiral::problems
