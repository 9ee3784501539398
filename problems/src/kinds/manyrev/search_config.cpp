// [search] of a many-revolution config (search_config.hpp).
#include "spiral/kinds/manyrev/search_config.hpp"

#include "spiral/io/config.hpp"
#include "spiral/kinds/manyrev/manyrev.hpp"

#include <fmt/core.h>

#include <cmath>

namespace spiral::problems {

namespace {
// Whether x is a whole number to rounding.
bool whole(double x) { return std::abs(x - std::round(x)) <= 1e-9 * std::max(1.0, std::abs(x)); }
}  // namespace

ManyRevSearchOptions read_manyrev_search(const ConfigReader& t, const ManyRevSpec& s) {
  ManyRevSearchOptions o;
  static_cast<SearchStops&>(o) = read_search_stops(t);
  const auto range = t.numbers("revolutions", 2, Bounds::positive());
  o.revolutions_min = range[0];
  o.revolutions_max = range[1];
  if (!(o.revolutions_min < o.revolutions_max))
    t.fail("revolutions", "must be [min, max] with min < max");
  o.revolution_step = t.number_or("revolution_step", o.revolution_step, Bounds::positive());
  const double spr = s.stages_per_revolution;
  if (!whole(o.revolution_step * spr))
    t.fail("revolution_step", fmt::format("times transfer.stages_per_revolution = {} must be a whole number of "
                                          "stages", s.stages_per_revolution));
  if (!whole(o.revolutions_min * spr))
    t.fail("revolutions", fmt::format("{} revolutions x {} stages per revolution is not a whole number",
                                      o.revolutions_min, s.stages_per_revolution));
  if (!whole((o.revolutions_max - o.revolutions_min) / o.revolution_step))
    t.fail("revolutions", fmt::format("max - min must be a multiple of revolution_step = {}", o.revolution_step));
  if (s.revolutions < o.revolutions_min || s.revolutions > o.revolutions_max ||
      !whole((s.revolutions - o.revolutions_min) / o.revolution_step))
    t.fail("revolutions", fmt::format("must contain transfer.revolutions = {} on its grid (min + k x {})",
                                      s.revolutions, o.revolution_step));
  o.step_revolutions = t.number_or("step_revolutions", o.step_revolutions, Bounds::positive());
  o.distribution = t.one_of_or("distribution", o.distribution, {"pareto", "cauchy", "uniform"});
  o.pareto_alpha = t.number_or("pareto_alpha", o.pareto_alpha, Bounds::positive());
  o.archive = t.string_or("archive", o.archive);
  if (o.archive.empty()) t.fail("archive", "must not be empty");
  o.status_seconds = t.number_or("status_seconds", o.status_seconds, Bounds{0.0, 86400.0, true, false});
  t.reject_unknown();
  return o;
}

}  // namespace spiral::problems
