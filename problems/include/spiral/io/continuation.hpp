// The [continuation] table that kinds with a throttle share: energy_to_fuel, a strictly
// decreasing list of epsilon in [0, 1] ending at 0, one solve each from the previous one's
// solution, epsilon weighting the quadratic ("energy") cost against the fuel cost
// (stage_terms.hpp EnergyToFuelTerm, crtbp.hpp ThrottleEnergyTerm):
//   J ~ (T_max / c) int [(1 - epsilon) T + epsilon T^2] dt.
#pragma once

#include <spiral/io/config.hpp>

#include <vector>

namespace spiral::problems {

// continuation.energy_to_fuel of `continuation` (refused, naming the key and the value:
// an empty list, an epsilon outside [0, 1], a list that does not decrease strictly or
// does not end at 0). Rejects the table's other keys.
std::vector<double> read_energy_to_fuel(const ConfigReader& continuation);

}  // namespace spiral::problems
