// The rendezvous schema (kinds/rendezvous/config.hpp).
#include "spiral/kinds/rendezvous/config.hpp"

#include <algorithm>
#include <cstdio>
#include <string>

namespace spiral::problems {

// ---------------------------------------------------------------------------------------
// The rendezvous schema. Each [table] has its reader; parse_rendezvous_config calls them in
// turn, so a new table is one more function and one more line there.
namespace {

std::string describe_epoch(const Epoch& e) {
  try {
    return format_epoch_tdb(e) + " TDB";
  } catch (const std::exception&) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "JD %.6f TDB", e.jd());
    return buf;
  }
}

bool before(const Epoch& a, const Epoch& b) { return (a.jd1 - b.jd1) + (a.jd2 - b.jd2) < 0.0; }

void read_problem(const ConfigReader& p, RendezvousConfig& c) {
  c.kind = p.one_of("kind", {"rendezvous"});
  c.name = p.optional_string("name").value_or("");
  p.reject_unknown();
}

}  // namespace

namespace {

void read_transfer(const ConfigReader& t, TransferConfig& tr) {
  tr.time_scale = t.one_of_or("time_scale", "TDB", {"TDB", "TT", "TAI", "UTC"});
  tr.departure = read_epoch(t, "departure_epoch", tr.time_scale, &tr.departure_epoch);
  tr.tof_days = t.number("tof_days", Bounds::positive());
  tr.stages = t.integer("stages", Bounds::at_least(1));
  tr.steps_per_stage = t.integer_or("steps_per_stage", tr.steps_per_stage, Bounds::closed(1, kMaxStepsPerStage));
  tr.max_steps_per_stage = read_max_steps_per_stage(t, tr.max_steps_per_stage, tr.steps_per_stage);
  tr.mu_sun_km3s2 = t.number_or("mu_sun_km3s2", tr.mu_sun_km3s2, Bounds::positive());
  tr.objective = t.one_of_or("objective", tr.objective, {"mass", "time"});
  if (tr.objective == "time") {
    if (!t.contains("tof_max_days")) t.fail_missing("tof_max_days", "required with transfer.objective = \"time\"");
    tr.tof_max_days = t.number("tof_max_days", Bounds::positive());
    if (tr.tof_days < kMinTimeTofMinDays)
      t.fail("tof_days", "must be at least 1 with transfer.objective = \"time\" (the shortest time of flight)");
    if (tr.tof_max_days < tr.tof_days) t.fail("tof_max_days", "must be at least transfer.tof_days");
  } else if (t.contains("tof_max_days")) {
    t.fail("tof_max_days", "only with transfer.objective = \"time\"");
  }
  t.reject_unknown();
}

// `epoch_key` is the [transfer] key blamed when a body's ephemeris does not cover the epoch.
void read_boundary(const ConfigReader& b, BoundaryConfig& out, const Epoch& epoch,
                   const ConfigReader& transfer, std::string_view epoch_key,
                   std::string_view what) {
  out.epoch = epoch;
  if (auto body = b.optional_string("body")) {
    if (!is_known_body(*body)) b.fail("body", "unknown body (known: " + known_bodies() + ")");
    out.body = ascii_lower(*body);
  }
  auto pos = b.optional_numbers("position_km", 3);
  auto vel = b.optional_numbers("velocity_kms", 3);
  if (pos && !vel) b.fail_missing("velocity_kms", "required with " + b.key_path("position_km"));
  if (vel && !pos) b.fail_missing("position_km", "required with " + b.key_path("velocity_kms"));
  if (!pos && out.body.empty())
    b.fail_missing("body", "give body, or position_km and velocity_kms, or both");
  if (pos) {
    out.position_km = Vec3((*pos)[0], (*pos)[1], (*pos)[2]);
    out.velocity_kms = Vec3((*vel)[0], (*vel)[1], (*vel)[2]);
    if (out.position_km->norm() == 0.0) b.fail("position_km", "must not be the zero vector");
  } else {
    // The body supplies the state: its ephemeris must cover the epoch.
    const Epoch first = ephemeris_first_epoch(out.body);
    const Epoch last = ephemeris_last_epoch(out.body);
    if (before(epoch, first) || before(last, epoch))
      transfer.fail(epoch_key, std::string(what) + " epoch " + describe_epoch(epoch) +
                                   " is outside the ephemeris of '" + out.body + "' (" +
                                   describe_epoch(first) + " to " + describe_epoch(last) + ")");
  }
  b.reject_unknown();
}

}  // namespace

void read_guess_revolutions(const ConfigReader& g, InitialGuessConfig& ig) {
  if (!g.contains("revolutions")) return;
  ig.revolutions = g.integer("revolutions", Bounds::non_negative());
  for (const char* key : {"throttle", "yaw_deg", "pitch_deg", "file"})
    if (g.contains(key))
      g.fail(key, "not with " + g.key_path("revolutions") + " (that guess chooses its own controls)");
}

RendezvousConfig parse_rendezvous_config(std::string_view text, std::string source_name) {
  return parse_rendezvous_config(parse_config_document(text, std::move(source_name)));
}

RendezvousConfig parse_rendezvous_config(const ConfigDocument& doc) {
  RendezvousConfig c;
  c.source = doc.source;
  c.text = doc.provenance_text;
  const ConfigReader root(doc);

  read_problem(root.table("problem"), c);
  read_spacecraft(root.table("spacecraft"), c.spacecraft);
  const ConfigReader transfer = root.table("transfer");
  read_transfer(transfer, c.transfer);
  read_boundary(root.table("departure"), c.departure, c.transfer.departure, transfer,
                "departure_epoch", "departure");
  read_boundary(root.table("arrival"), c.arrival, c.transfer.arrival(), transfer, "tof_days",
                "arrival");
  if (c.transfer.objective == "time") {
    // The boundaries move with the dates, so they must come from the ephemeris; the
    // latest arrival must lie within it (2 days' margin for the jerk stencil).
    if (c.departure.has_state() || c.arrival.has_state())
      transfer.fail("objective", "needs [departure] and [arrival] given by body only (an explicit state does not move with the arrival date)");
    const Epoch latest = c.transfer.departure.plus_days(c.transfer.tof_max_days + 2.0);
    if (before(ephemeris_last_epoch(c.arrival.body), latest))
      transfer.fail("tof_max_days", "the latest arrival " + describe_epoch(latest) + " is outside the ephemeris of '" +
                                        c.arrival.body + "'");
  }
  if (auto g = root.optional_table("initial_guess")) {
    read_guess_revolutions(*g, c.initial_guess);
    read_initial_guess(*g, c.initial_guess);
  }
  if (auto s = root.optional_table("solver")) c.solver = read_solver_options(*s);
  c.portfolio.entries = builtin_portfolio(c.solver);
  if (auto p = root.optional_table("portfolio")) read_portfolio(*p, c.solver, c.portfolio);
  // The eclipse model needs a body between the spacecraft and the Sun (kind = "manyrev").
  if (root.contains("eclipse"))
    root.fail("eclipse", "a heliocentric transfer has no occulting body: the eclipse model is for planet-centred "
                         "problems (kind = \"manyrev\")");
  root.reject_unknown();
  return c;
}

RendezvousConfig load_rendezvous_config(const std::string& path) {
  return parse_rendezvous_config(load_config_document(path));
}

}  // namespace spiral::problems
