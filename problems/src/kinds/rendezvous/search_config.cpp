// TOML schema of a basin-hopping search over departure and arrival dates.
#include "spiral/kinds/rendezvous/search_config.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <thread>

namespace spiral::problems {
namespace {

std::string fmt_num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

// A TDB epoch given as a string or a TOML local date / date-time, and its text;
// nullopt when absent.
std::optional<std::pair<std::string, Epoch>> read_epoch(const ConfigReader& r, std::string_view key) {
  std::string text;
  if (auto e = optional_epoch(r, key, "TDB", &text)) return std::make_pair(text, *e);
  return std::nullopt;
}

std::pair<std::string, Epoch> require_epoch(const ConfigReader& r, std::string_view key) {
  auto e = read_epoch(r, key);
  if (!e) r.fail_missing(key);
  return *e;
}

std::string read_body(const ConfigReader& b) {
  const std::string body = b.string("body");
  if (!is_known_body(body)) b.fail("body", "unknown body (known: " + known_bodies() + ")");
  b.reject_unknown();
  return ascii_lower(body);
}

}  // namespace

SearchConfig parse_search_config(std::string_view text, std::string source_name) {
  return parse_search_config(parse_config_document(text, std::move(source_name)));
}

SearchConfig parse_search_config(const ConfigDocument& doc) {
  SearchConfig c;
  c.source = doc.source;
  c.text = doc.provenance_text;
  const ConfigReader root(doc);

  {
    const ConfigReader p = root.table("problem");
    c.kind = p.one_of("kind", {"search"});
    c.name = p.optional_string("name").value_or("");
    p.reject_unknown();
  }
  {
    const ConfigReader s = root.table("spacecraft");
    c.spacecraft.mass_kg = s.number("mass_kg", Bounds::positive());
    c.spacecraft.thrust_n = s.number("thrust_n", Bounds::positive());
    c.spacecraft.isp_s = s.number("isp_s", Bounds::positive());
    s.reject_unknown();
  }
  {
    const ConfigReader t = root.table("transfer");
    c.stages = t.integer("stages", Bounds::at_least(1));
    c.steps_per_stage = t.integer_or("steps_per_stage", c.steps_per_stage, Bounds::closed(1, kMaxStepsPerStage));
    c.mu_sun_km3s2 = t.number_or("mu_sun_km3s2", c.mu_sun_km3s2, Bounds::positive());
    t.reject_unknown();
  }
  c.departure_body = read_body(root.table("departure"));
  c.arrival_body = read_body(root.table("arrival"));

  const ConfigReader w = root.table("window");
  {
    auto [t0min_text, t0min] = require_epoch(w, "departure_min");
    auto [t0max_text, t0max] = require_epoch(w, "departure_max");
    c.window.departure_min_text = t0min_text;
    c.window.departure_max_text = t0max_text;
    c.window.departure_min = t0min;
    c.window.departure_max = t0max;
    if (!(t0max.days_since(t0min) > 0.0))
      w.fail("departure_max", "must be after window.departure_min = " + w.written("departure_min"));
    c.window.tof_min_days = w.number("tof_min_days", Bounds::positive());
    c.window.tof_max_days = w.number("tof_max_days", Bounds::positive());
    if (c.window.tof_min_days > c.window.tof_max_days)
      w.fail("tof_min_days", "must not exceed window.tof_max_days = " + w.written("tof_max_days"));
    w.reject_unknown();
    // Ephemeris coverage of the whole box.
    const Epoch dep_first = ephemeris_first_epoch(c.departure_body);
    const Epoch dep_last = ephemeris_last_epoch(c.departure_body);
    if (t0min.days_since(dep_first) < 0.0 || dep_last.days_since(t0max) < 0.0)
      w.fail("departure_min", "departure window " + format_epoch_tdb(t0min) + " to " + format_epoch_tdb(t0max) +
                                  " is outside the ephemeris of '" + c.departure_body + "' (" +
                                  format_epoch_tdb(dep_first) + " to " + format_epoch_tdb(dep_last) + ")");
    const Epoch arr_last = ephemeris_last_epoch(c.arrival_body);
    const Epoch arr_first = ephemeris_first_epoch(c.arrival_body);
    if (arr_last.days_since(t0max.plus_days(c.window.tof_max_days)) < 0.0 ||
        t0min.plus_days(c.window.tof_min_days).days_since(arr_first) < 0.0)
      w.fail("tof_max_days", "latest arrival is outside the ephemeris of '" + c.arrival_body + "'");
  }

  {
    const ConfigReader g = root.table("initial_guess");
    auto& ig = c.initial_guess;
    read_guess_controls(g, ig);
    if (auto e = read_epoch(g, "departure_epoch")) {
      ig.departure_epoch_text = e->first;
      ig.departure = e->second;
      const double d0 = ig.departure->days_since(c.window.departure_min);
      const double span = c.window.departure_max.days_since(c.window.departure_min);
      if (d0 < 0.0 || d0 > span) g.fail("departure_epoch", "must lie in the departure window");
    } else if (ig.file.empty()) {
      g.fail_missing("departure_epoch", "required without initial_guess.file");
    }
    ig.tof_days = g.optional_number("tof_days", Bounds::positive());
    if (!ig.tof_days && ig.file.empty()) g.fail_missing("tof_days", "required without initial_guess.file");
    if (ig.tof_days && (*ig.tof_days < c.window.tof_min_days || *ig.tof_days > c.window.tof_max_days))
      g.fail("tof_days", "must lie in [window.tof_min_days, window.tof_max_days] = [" +
                             fmt_num(c.window.tof_min_days) + ", " + fmt_num(c.window.tof_max_days) + "]");
    g.reject_unknown();
  }

  {
    ddp::Options defaults;
    defaults.penalty = {10.0};
    defaults.trust_region_initial = 0.1;
    defaults.max_iterations = 600;
    if (auto s = root.optional_table("solver"))
      c.solver = read_solver_options(*s, defaults);
    else
      c.solver = defaults;
  }

  {
    const ConfigReader s = root.table("search");
    auto& o = c.search;
    o.seed = static_cast<std::uint64_t>(s.integer64("seed", Bounds::non_negative()));
    const bool have_hops = s.contains("max_hops");
    const bool have_minutes = s.contains("minutes");
    const bool have_stall = s.contains("max_hops_without_improvement");
    if (have_hops) o.max_hops = s.integer("max_hops", Bounds::non_negative());
    if (have_minutes) o.minutes = s.number("minutes", Bounds::positive());
    if (have_stall)
      o.max_hops_without_improvement = s.integer("max_hops_without_improvement", Bounds::at_least(1));
    if (!have_hops && !have_minutes && !have_stall)
      s.fail_missing("max_hops", "give at least one of max_hops, minutes, max_hops_without_improvement");
    o.distribution = s.one_of_or("distribution", o.distribution, {"pareto", "cauchy", "uniform"});
    o.pareto_alpha = s.number_or("pareto_alpha", o.pareto_alpha, Bounds::positive());
    if (auto st = s.optional_numbers("step_days", 2, Bounds::positive())) o.step_days = *st;
    o.rho_time_hop = s.number_or("rho_time_hop", o.rho_time_hop, Bounds::closed(0.0, 1.0));
    if (auto sp = s.optional_number("synodic_period_days", Bounds::positive())) {
      o.synodic_period_days = *sp;
      o.synodic_period_given = true;
    } else {
      o.synodic_period_days = synodic_period_days(c.departure_body, c.arrival_body, c.window.departure_min);
      if (!std::isfinite(o.synodic_period_days) || !(o.synodic_period_days > 0.0))
        s.fail_missing("synodic_period_days", "the bodies' synodic period is not finite: give it");
    }
    o.time_hop_together = s.boolean_or("time_hop_together", o.time_hop_together);
    o.threads_per_solve = s.integer_or("threads_per_solve", o.threads_per_solve, Bounds::closed(1, 256));
    if (s.contains("concurrency")) {
      o.concurrency = s.integer("concurrency", Bounds::closed(1, 1024));
      o.concurrency_given = true;
    } else {
      const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
      o.concurrency = std::max(1, cores / o.threads_per_solve);
    }
    o.restart_after_failures = s.integer_or("restart_after_failures", o.restart_after_failures, Bounds::non_negative());
    o.migration_every_hops = s.integer_or("migration_every_hops", o.migration_every_hops, Bounds::closed(1, 1'000'000));
    o.migration = s.one_of_or("migration", o.migration, {"ring", "broadcast-best"});
    o.archive = s.string_or("archive", o.archive);
    if (o.archive.empty()) s.fail("archive", "must not be empty");
    o.status_seconds = s.number_or("status_seconds", o.status_seconds, Bounds{0.0, 86400.0, true, false});
    o.archive_queue = s.integer_or("archive_queue", o.archive_queue, Bounds::closed(1, 1'000'000));
    o.archive_retry_minutes =
        s.number_or("archive_retry_minutes", o.archive_retry_minutes, Bounds{0.0, 10080.0, true, false});
    s.reject_unknown();
  }
  c.solver.threads = c.search.threads_per_solve;
  if (const std::string msg = c.solver.validate(); !msg.empty())
    throw ConfigError("search.threads_per_solve", std::to_string(c.search.threads_per_solve), msg, c.source);
  // The eclipse model needs a body between the spacecraft and the Sun (kind = "manyrev").
  if (root.contains("eclipse"))
    root.fail("eclipse", "a heliocentric transfer has no occulting body: the eclipse model is for planet-centred "
                         "problems (kind = \"manyrev\")");
  root.reject_unknown();
  return c;
}

SearchConfig load_search_config(const std::string& path) {
  return parse_search_config(load_config_document(path));
}

VariableTimeSpec make_variable_time_spec(const SearchConfig& c) {
  VariableTimeSpec s;
  s.mass_kg = c.spacecraft.mass_kg;
  s.thrust_n = c.spacecraft.thrust_n;
  s.isp_s = c.spacecraft.isp_s;
  s.mu_sun_km3s2 = c.mu_sun_km3s2;
  s.stages = c.stages;
  s.steps_per_stage = c.steps_per_stage;
  s.departure_body = c.departure_body;
  s.arrival_body = c.arrival_body;
  s.reference = c.window.departure_min;
  s.t0_min = c.window.departure_min;
  s.t0_max = c.window.departure_max;
  s.tf_min = c.window.departure_min.plus_days(c.window.tof_min_days);
  s.tf_max = c.window.departure_max.plus_days(c.window.tof_max_days);
  s.tof_min_days = c.window.tof_min_days;
  s.tof_max_days = c.window.tof_max_days;
  return s;
}

}  // namespace spiral::problems
