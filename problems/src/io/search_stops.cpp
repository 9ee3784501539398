// The seed and stop criteria of a [search] table (search_stops.hpp).
#include "spiral/io/search_stops.hpp"

#include "spiral/io/config.hpp"

namespace spiral::problems {

SearchStops read_search_stops(const ConfigReader& t) {
  SearchStops o;
  o.seed = static_cast<std::uint64_t>(t.integer64("seed", Bounds::non_negative()));
  const bool have_hops = t.contains("max_hops"), have_minutes = t.contains("minutes"),
             have_stall = t.contains("max_hops_without_improvement");
  if (have_hops) o.max_hops = t.integer("max_hops", Bounds::non_negative());
  if (have_minutes) o.minutes = t.number("minutes", Bounds::positive());
  if (have_stall) o.max_hops_without_improvement = t.integer("max_hops_without_improvement", Bounds::at_least(1));
  if (!have_hops && !have_minutes && !have_stall)
    t.fail_missing("max_hops", "give at least one of max_hops, minutes, max_hops_without_improvement");
  return o;
}

}  // namespace spiral::problems
