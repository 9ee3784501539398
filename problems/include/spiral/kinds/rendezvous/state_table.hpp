// A rendezvous solution as a table of states for `spiral export` (io/state_table.hpp).
#pragma once

#include <spiral/io/state_table.hpp>

#include <nlohmann/json.hpp>

#include <string>

namespace spiral::problems {

// per_stage = 1: the solution's own stage boundaries. per_stage = n > 1: the solution's
// controls re-integrated from the departure state by the adaptive RK8(7) at `rtol` (as
// `spiral verify` does), n rows per stage at equal times. Heliocentric, in the J2000
// ecliptic; the OEM writer rotates the rows to ICRF axes (icrf_from_ecliptic_j2000).
// SolutionError for a malformed file, ReintegrationFailure if the integration cannot end.
StateTable rendezvous_state_table(const nlohmann::json& j, const std::string& source, int per_stage, double rtol);

}  // namespace spiral::problems
