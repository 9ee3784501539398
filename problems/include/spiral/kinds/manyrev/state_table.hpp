// A many-revolution solution as a table of states for `spiral export` (io/state_table.hpp).
#pragma once

#include <spiral/io/state_table.hpp>

#include <nlohmann/json.hpp>

#include <string>

namespace spiral::problems {

// per_stage = 1: the solution's own stage boundaries. per_stage = n > 1: the solution's
// controls re-integrated from its initial state by the adaptive RK8(7) at `rtol` in the
// anomaly domain (eq. 4.13, as `spiral verify` does), n rows per stage at equal anomaly
// steps. Rows in increasing time (a backward transfer is reversed). The frame: the
// Earth's equator with ICRF axes (OEM: ICRF), or for Mars the frame of
// mars_equatorial_from_ecliptic at the epoch, which the OEM writer rotates to ICRF axes.
// SolutionError for a malformed file, ReintegrationFailure if the integration cannot end.
StateTable manyrev_state_table(const nlohmann::json& j, const std::string& source, int per_stage, double rtol);

}  // namespace spiral::problems
