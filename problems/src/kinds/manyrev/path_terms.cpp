// The many-revolution kind's configurable stage terms (path_terms.hpp).
#include <spiral/kinds/manyrev/path_terms.hpp>

#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace spiral::problems {

void PathConstraints::validate() const {
  const auto bad = [](const std::string& what) { throw std::invalid_argument("ManyRevSpec: " + what); };
  if (!(periapsis_weight >= 0) || !(apoapsis_weight >= 0) || !std::isfinite(periapsis_weight) ||
      !std::isfinite(apoapsis_weight))
    bad("path-constraint weights must be finite and non-negative");
  if (periapsis_weight > 0 && !(periapsis_min_km > 0 && std::isfinite(periapsis_min_km)))
    bad("periapsis_min_km must be positive");
  if (apoapsis_weight > 0 && !(apoapsis_max_km > 0 && std::isfinite(apoapsis_max_km)))
    bad("apoapsis_max_km must be positive");
  if (!continuation.empty() && continuation.back() != 1.0) bad("the penalty continuation must end at 1");
  for (std::size_t i = 0; i < continuation.size(); ++i)
    if (!(continuation[i] > 0.0) || (i > 0 && !(continuation[i] > continuation[i - 1])))
      bad("the penalty continuation's factors must be positive and increase");
  if (!(eclipse_duration_weight >= 0) || !std::isfinite(eclipse_duration_weight))
    bad("the eclipse-duration weight must be finite and non-negative");
  if (eclipse_duration_weight > 0 && !(eclipse_duration_max_min > 0 && std::isfinite(eclipse_duration_max_min)))
    bad("eclipse_duration_max_min must be positive");
}

void read_path_constraints(const ConfigReader& p, PathConstraints& s) {
  if (auto r = p.optional_number("periapsis_min_km", Bounds::positive())) {
    s.periapsis_min_km = *r;
    s.periapsis_weight = p.number_or("periapsis_weight", 1e6, Bounds::positive());
  } else if (p.contains("periapsis_weight")) {
    p.fail_missing("periapsis_min_km", "required with " + p.key_path("periapsis_weight"));
  }
  if (auto r = p.optional_number("apoapsis_max_km", Bounds::positive())) {
    s.apoapsis_max_km = *r;
    s.apoapsis_weight = p.number_or("apoapsis_weight", 1e3, Bounds::positive());
  } else if (p.contains("apoapsis_weight")) {
    p.fail_missing("apoapsis_max_km", "required with " + p.key_path("apoapsis_weight"));
  }
  if (auto d = p.optional_number("eclipse_duration_max_min", Bounds::positive())) {
    s.eclipse_duration_max_min = *d;
    s.eclipse_duration_weight = p.number_or("eclipse_duration_weight", 1e3, Bounds::positive());
    // Every stage whose orbit crosses the shadow by default (smooth in the state); the
    // thesis' sec. 6.2.5 charges only the stages in it ("in_shadow").
    s.eclipse_stages = p.one_of_or("eclipse_stages", "eclipse_season", {"in_shadow", "eclipse_season"}) == "in_shadow"
                           ? EclipseStages::in_shadow
                           : EclipseStages::eclipse_season;
  } else {
    for (const char* key : {"eclipse_duration_weight", "eclipse_stages"})
      if (p.contains(key)) p.fail_missing("eclipse_duration_max_min", "required with " + p.key_path(key));
  }
  // The penalty continuation: factors in (0, 1], increasing strictly, ending at 1.
  if (auto f = p.optional_numbers("continuation")) {
    if (!s.any()) p.fail("continuation", "scales the penalty weights, but no bound is given");
    if (f->empty()) p.fail("continuation", "must list at least one factor");
    for (std::size_t i = 0; i < f->size(); ++i) {
      if (!((*f)[i] > 0.0 && (*f)[i] <= 1.0))
        p.fail("continuation", fmt::format("factor {} is outside (0, 1]", (*f)[i]));
      if (i > 0 && !((*f)[i] > (*f)[i - 1]))
        p.fail("continuation", fmt::format("must increase strictly ({} follows {})", (*f)[i], (*f)[i - 1]));
    }
    if (f->back() != 1.0)
      p.fail("continuation", fmt::format("must end at 1 (the weights given), not {}", f->back()));
    s.continuation = *f;
  }
  if (s.periapsis_weight > 0 && s.apoapsis_weight > 0 && !(s.periapsis_min_km < s.apoapsis_max_km))
    p.fail("apoapsis_max_km", "must exceed " + p.key_path("periapsis_min_km") + " = " + p.written("periapsis_min_km"));
  p.reject_unknown();
}

}  // namespace spiral::problems
