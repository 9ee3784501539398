// [search] of a CRTBP config (search_config.hpp).
#include "spiral/kinds/crtbp/search_config.hpp"

#include "spiral/io/config.hpp"

namespace spiral::problems {

CrtbpSearchOptions read_crtbp_search(const ConfigReader& t) {
  CrtbpSearchOptions o;
  static_cast<SearchStops&>(o) = read_search_stops(t);
  o.step = t.number_or("step", o.step, Bounds::positive());
  o.distribution = t.one_of_or("distribution", o.distribution, {"pareto", "cauchy", "uniform"});
  o.pareto_alpha = t.number_or("pareto_alpha", o.pareto_alpha, Bounds::positive());
  o.concurrency = t.integer_or("concurrency", o.concurrency, Bounds::closed(1, 1024));
  o.archive = t.string_or("archive", o.archive);
  if (o.archive.empty()) t.fail("archive", "must not be empty");
  t.reject_unknown();
  return o;
}

std::optional<CrtbpSearchOptions> read_optional_crtbp_search(const ConfigReader& root) {
  const auto t = root.optional_table("search");
  if (!t) return std::nullopt;
  return read_crtbp_search(*t);
}

}  // namespace spiral::problems
