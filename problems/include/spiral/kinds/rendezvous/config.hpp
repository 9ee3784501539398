// The rendezvous schema (kind = "rendezvous", thesis sec. 3.9): [problem], [spacecraft],
// [transfer], [departure], [arrival], [initial_guess], [solver], [portfolio].
#pragma once

#include <spiral/io/config.hpp>

#include <optional>
#include <string>
#include <string_view>

namespace spiral::problems {

// ---------------------------------------------------------------------------------------
// Rendezvous problem (kind = "rendezvous"): from a departure state to a target state
// after a fixed time of flight, maximizing final mass (thesis eq. 3.47).

struct TransferConfig {
  std::string departure_epoch;   // as written (a TOML local date or date-time is also accepted)
  std::string time_scale = "TDB";  // of departure_epoch: TDB, TT, TAI or UTC
  Epoch departure;               // departure_epoch converted to TDB
  double tof_days = 0.0;
  int stages = 0;
  int steps_per_stage = 2;       // fixed integration steps per stage
  // `spiral solve`: a converged solution that an adaptive RK8(7) does not reproduce
  // within 10 km and 1 mm/s is solved again from itself with twice the steps per
  // stage, up to this many (default max(8, steps_per_stage); = steps_per_stage: never).
  int max_steps_per_stage = 8;
  double mu_sun_km3s2 = 1.32712440018e11;
  // "mass" (maximize the final mass at the fixed tof_days, eq. 3.47) or "time" (minimize
  // the time of flight over [kMinTimeTofMinDays, tof_max_days], starting from tof_days;
  // both boundaries must then be bodies, whose states move with the arrival date).
  std::string objective = "mass";
  double tof_max_days = 0.0;     // objective = "time" only (required there)
  [[nodiscard]] Epoch arrival() const { return departure.plus_days(tof_days); }
};
// Shortest time of flight a minimum-time solve may reach, days.
inline constexpr double kMinTimeTofMinDays = 1.0;

// A boundary of the transfer: a body of the ephemeris and/or an explicit state
// (heliocentric ecliptic J2000, km and km/s). The explicit state, when given, is what
// the dynamics use; the body is then a label. With a body only, the epoch is checked to
// lie within the body's ephemeris range.
struct BoundaryConfig {
  std::string body;                   // lower case; "" when not given
  std::optional<Vec3> position_km;    // given together with velocity_kms, or neither
  std::optional<Vec3> velocity_kms;
  Epoch epoch;                        // departure, or departure + tof_days (TDB)
  [[nodiscard]] bool has_state() const { return position_km.has_value(); }
};

struct RendezvousConfig {
  std::string source;  // path (or source name) the config came from
  std::string text;    // the file contents, kept for provenance
  std::string kind = "rendezvous";
  std::string name;    // [problem] name, "" when absent
  SpacecraftConfig spacecraft;
  TransferConfig transfer;
  BoundaryConfig departure;
  BoundaryConfig arrival;
  InitialGuessConfig initial_guess;
  ddp::Options solver;  // [solver], validated
  PortfolioConfig portfolio;  // [portfolio]
};

// [initial_guess] revolutions (a non-negative integer) of the rendezvous schema; call
// before read_initial_guess, which refuses the keys no schema asked for.
void read_guess_revolutions(const ConfigReader& g, InitialGuessConfig& ig);

// Parse and validate; throw ConfigError. `source_name` is used in messages and to
// resolve relative paths inside the config.
RendezvousConfig parse_rendezvous_config(const ConfigDocument& doc);
RendezvousConfig parse_rendezvous_config(std::string_view text, std::string source_name);
RendezvousConfig load_rendezvous_config(const std::string& path);

}  // namespace spiral::problems
