// The [continuation] table (io/continuation.hpp).
#include <spiral/io/continuation.hpp>

#include <fmt/core.h>

namespace spiral::problems {

std::vector<double> read_energy_to_fuel(const ConfigReader& h) {
  const std::vector<double> eps = h.numbers("energy_to_fuel");
  if (eps.empty()) h.fail("energy_to_fuel", "must list at least one epsilon");
  for (std::size_t i = 0; i < eps.size(); ++i) {
    if (!(eps[i] >= 0.0 && eps[i] <= 1.0)) h.fail("energy_to_fuel", fmt::format("epsilon {} is outside [0, 1]", eps[i]));
    if (i > 0 && !(eps[i] < eps[i - 1]))
      h.fail("energy_to_fuel", fmt::format("must decrease strictly ({} follows {})", eps[i], eps[i - 1]));
  }
  if (eps.back() != 0.0)
    h.fail("energy_to_fuel", fmt::format("must end at 0 (the fuel-optimal problem), not {}", eps.back()));
  h.reject_unknown();
  return eps;
}

}  // namespace spiral::problems
