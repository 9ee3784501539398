// What other tools need of Spiral's frames and epochs to read its trajectories
// (`spiral export`, spiral/io/state_table.hpp).
#pragma once

#include <spiral/astro/ephemeris.hpp>

#include <Eigen/Core>

#include <string>

namespace spiral::problems {

// The rotation from the J2000 ecliptic of ephemeris.hpp (JPL's: the ICRF rotated about x
// by the IAU 1976 obliquity 84381.448") to the ICRF axes: r_icrf = M r_ecliptic. With
// this obliquity the ecliptic is JPL's ECLIPJ2000, and the ICRF axes are those of
// EME2000 to the frame bias (< 0.1"), which Spiral does not model.
Eigen::Matrix3d icrf_from_ecliptic_j2000();

// ISO 8601 TDB with `decimals` (0-9) digits of the second, e.g. with 6
// "2007-04-10T12:00:00.000000". EphemerisError for a non-finite epoch or decimals
// outside 0-9.
std::string format_epoch_tdb(const Epoch& e, int decimals);

}  // namespace spiral::problems
