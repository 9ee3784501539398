// [search] of a CRTBP config (search_config.hpp).
#include "spiral/kinds/crtbp/search_config.hpp"

#include "spiral/io/config.hpp"

namespace spiral::problems {

CrtbpSearchOptions read_crtbp_search(const ConfigReader& t) {
  CrtbpSearchOptions o;
  o.seed = static_cast<std::uint64_t>(t.integer64("seed", Bounds::non_negative()));
  const bool have_hops = t.contains("max_hops"), have_minutes = t.contains("minutes"),
             have_stall = t.contains("max_hops_without_improvement");
  if (have_hops) o.max_hops = t.integer("max_hops", Bounds::non_negative());
  if (have_minutes) o.minutes = t.number("minutes", Bounds::positive());
  if (have_stall) o.max_hops_without_improvement = t.integer("max_hops_without_improvement", Bounds::at_least(1));
  if (!have_hops && !have_minutes && !have_stall)
    t.fail_missing("max_hops", "give at least one of max_hops, minutes, max_hops_without_improvement");
  o.step = t.number_or("step", o.step, Bounds::positive());
  o.distribution = t.one_of_or("distribution", o.distribution, {"pareto", "cauchy", "uniform"});
  o.pareto_alpha = t.number_or("pareto_alpha", o.pareto_alpha, Bounds::positive());
  o.archive = t.string_or("archive", o.archive);
  if (o.archive.empty()) t.fail("archive", "must not be empty");
  t.reject_unknown();
  return o;
}

std::optional<CrtbpSearchOptions> read_crtbp_search(const ConfigReader& root, std::size_t phases) {
  const auto t = root.optional_table("search");
  if (!t) return std::nullopt;
  CrtbpSearchOptions o = read_crtbp_search(*t);
  if (phases > 0)
    root.table("transfer").fail("phases", "`spiral search` hops the controls of a single-phase CRTBP transfer; a "
                                          "multi-phase one has no [search]");
  return o;
}

}  // namespace spiral::problems
