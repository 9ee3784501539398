// The many-revolution schema (kind = "manyrev", kinds/manyrev/manyrev.hpp).
#include <spiral/kinds/manyrev/manyrev.hpp>

#include <spiral/io/continuation.hpp>
#include <spiral/kinds/manyrev/path_terms.hpp>

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>

namespace spiral::problems {

// ---------------------------------------------------------------------------
// Config

namespace {
void read_problem_table(const ConfigReader& p, ManyRevSpec& s) {
  p.one_of("kind", {"manyrev"});
  s.name = p.optional_string("name").value_or("");
  p.reject_unknown();
}

void read_transfer_table(const ConfigReader& t, ManyRevSpec& s, int& max_steps_per_stage) {
  const std::string st = t.one_of("state", {"mee", "cartesian"});
  s.state = st == "mee" ? StateRep::mee : StateRep::cartesian;
  s.anomaly = anomaly_from(t.one_of("anomaly", {"true", "eccentric", "mean"}));
  s.revolutions = t.number("revolutions", Bounds::positive());
  s.stages_per_revolution = t.integer("stages_per_revolution", Bounds::at_least(1));
  s.steps_per_stage = t.integer_or("steps_per_stage", 1, Bounds::closed(1, kMaxStepsPerStage));
  max_steps_per_stage = read_max_steps_per_stage(t, max_steps_per_stage, s.steps_per_stage);
  const double n = s.revolutions * s.stages_per_revolution;
  if (std::abs(n - std::round(n)) > 1e-9 * n)
    t.fail("revolutions", fmt::format("revolutions x stages_per_revolution = {} must be a whole number of stages", n));
  if (n > 5e7) t.fail("revolutions", fmt::format("{} stages is more than the 50,000,000 supported", n));
  // "backward": integrate from the given state back in time (sec. 6.2.6).
  s.backward = t.one_of_or("direction", "forward", {"forward", "backward"}) == "backward";
  s.objective = t.one_of_or("objective", "mass", {"mass", "time"}) == "time" ? ManyRevObjective::time
                                                                              : ManyRevObjective::mass;
  if (auto tt = t.optional_number("target_time_days", Bounds::positive())) {
    if (s.objective == ManyRevObjective::time)
      t.fail("target_time_days", "fixes the time of flight: it needs objective = \"mass\"");
    s.target_time_days = *tt;
  }
  const std::string scale = t.one_of_or("time_scale", "TDB", {"TDB", "TT", "TAI", "UTC"});
  s.epoch = read_epoch(t, "epoch", scale);
  t.reject_unknown();
}

// The central bodies and their default constants: the Earth of Table 4.1 (J3, J4
// EGM96-like) and Mars of Table 6.4 (no default J3, J4: give them to use them). A new body
// is a line here and its frame in sun_planetocentric (astro/ephemeris.hpp).
struct CentralBodyDefaults {
  const char* name;
  double mu_km3s2, radius_km, J2, J3, J4;
};
constexpr double kNoDefault = std::numeric_limits<double>::quiet_NaN();
constexpr CentralBodyDefaults kCentralBodies[] = {
    {"earth", 398600.44, 6378.136, 1.0826265e-3, -2.5327e-6, -1.6196e-6},
    {"mars", 42828.3, 3389.9, 1.96045e-3, kNoDefault, kNoDefault},
};

// The constants of [earth] and [central_body], over the defaults already in s.
void read_body_constants(const ConfigReader& e, ManyRevSpec& s) {
  s.mu_earth_km3s2 = e.number_or("mu_km3s2", s.mu_earth_km3s2, Bounds::positive());
  s.r_earth_km = e.number_or("radius_km", s.r_earth_km, Bounds::positive());
  s.J2 = e.number_or("j2", s.J2);
  s.J3 = e.number_or("j3", s.J3);
  s.J4 = e.number_or("j4", s.J4);
  e.reject_unknown();
}

// [earth]: the Earth's constants.
void read_earth_table(const ConfigReader& e, ManyRevSpec& s) { read_body_constants(e, s); }

void read_central_body_table(const ConfigReader& b, ManyRevSpec& s) {
  const std::string name = b.one_of("name", {"earth", "mars"});
  for (const auto& d : kCentralBodies)
    if (name == d.name) {
      s.central_body = d.name;
      s.mu_earth_km3s2 = d.mu_km3s2;
      s.r_earth_km = d.radius_km;
      s.J2 = d.J2;
      s.J3 = d.J3;
      s.J4 = d.J4;
    }
  read_body_constants(b, s);
}

void read_perturbations_table(const ConfigReader& p, ManyRevSpec& s) {
  s.j2 = p.boolean_or("j2", false);
  s.j3 = p.boolean_or("j3", false);
  s.j4 = p.boolean_or("j4", false);
  s.moon = p.boolean_or("moon", false);
  s.sun = p.boolean_or("sun", false);
  if (s.moon && s.central_body != "earth")
    p.fail("moon", "the Moon perturbs an Earth-centred transfer, not one about " + s.central_body);
  for (const auto& [key, on, J] : {std::tuple{"j3", s.j3, &s.J3}, std::tuple{"j4", s.j4, &s.J4}}) {
    if (on && !std::isfinite(*J))
      p.fail(key, std::string("needs central_body.") + key + ": " + s.central_body + " has no default");
  }
  p.reject_unknown();
}

void read_moon_table(const ConfigReader& m, ManyRevSpec& s) {
  s.mu_moon_km3s2 = m.number_or("mu_km3s2", s.mu_moon_km3s2, Bounds::positive());
  // "table_4_2": the thesis' elements at 2000-01-01 (ch. 4); "erfa": ERFA's Moon at the
  // transfer's epoch, osculating (sec. 5.3.2).
  s.moon_ephemeris = m.one_of_or("ephemeris", "table_4_2", {"table_4_2", "erfa"}) == "erfa" ? MoonEphemeris::erfa
                                                                                             : MoonEphemeris::table_4_2;
  m.reject_unknown();
}

void read_sun_table(const ConfigReader& t, ManyRevSpec& s) {
  s.mu_sun_km3s2 = t.number_or("mu_km3s2", s.mu_sun_km3s2, Bounds::positive());
  s.r_sun_km = t.number_or("radius_km", s.r_sun_km, Bounds::positive());
  s.sun_time_mirrored = t.one_of_or("time", "physical", {"physical", "mirrored"}) == "mirrored";
  if (s.sun_time_mirrored && !s.backward)
    t.fail("time", "\"mirrored\" is for transfers backward in time (transfer.direction = \"backward\")");
  t.reject_unknown();
}

// [eclipse] (sec. 5.1-5.2): the smoothed conical shadow of the Earth; its presence turns it on.
void read_eclipse_table(const ConfigReader& t, ManyRevSpec& s) {
  t.one_of_or("model", "smoothed_conical", {"smoothed_conical"});
  s.eclipse.enabled = t.boolean_or("enabled", true);
  s.eclipse.sharpness = t.number("sharpness", Bounds::positive());
  s.eclipse.transition = t.number_or("transition", 1.0, Bounds::positive());
  s.eclipse.mesh_updates = t.integer_or("mesh_updates", 0, Bounds::closed(0, 20));
  t.reject_unknown();
}

// Either MEE (p_km, f, g, h, k, L_deg), classical elements (a_km, e, i_deg,
// raan_deg, argp_deg, true_anomaly_deg) or a Cartesian state.
void read_initial_orbit(const ConfigReader& o, ManyRevSpec& s) {
  const double mu = s.mu_earth_km3s2;
  const bool has_mee = o.contains("p_km"), has_kep = o.contains("a_km"), has_rv = o.contains("position_km");
  if (int(has_mee) + int(has_kep) + int(has_rv) != 1)
    o.fail_missing("p_km", "give exactly one of p_km (MEE), a_km (classical) or position_km (Cartesian)");
  constexpr double d2r = M_PI / 180.0;
  if (has_mee) {
    s.initial_mee = {o.number("p_km", Bounds::positive()), o.number("f"), o.number("g"), o.number("h"), o.number("k"),
                     o.number_or("L_deg", 0.0) * d2r};
    if (s.initial_mee[1] * s.initial_mee[1] + s.initial_mee[2] * s.initial_mee[2] >= 1.0)
      o.fail("f", "f^2 + g^2 must be below 1 (an elliptic orbit)");
    Eigen::Vector3d r, v;
    geo::mee_to_cartesian(geo::Mee(s.initial_mee.data()), mu, r, v);
    s.initial_rv = {r[0], r[1], r[2], v[0], v[1], v[2]};
  } else if (has_kep) {
    const double a = o.number("a_km", Bounds::positive());
    const double e = o.number("e", Bounds{0.0, 1.0, false, true});
    const double i = o.number("i_deg", Bounds::closed(0.0, 179.0));
    const double raan = o.number_or("raan_deg", 0.0), argp = o.number_or("argp_deg", 0.0);
    const double nu = o.number_or("true_anomaly_deg", 0.0);
    if (a * (1 - e) <= s.r_earth_km) o.fail("a_km", "periapsis is below the central body's surface");
    const geo::Mee m = geo::classical_to_mee(a, e, i * d2r, raan * d2r, argp * d2r, nu * d2r);
    for (int c = 0; c < 6; ++c) s.initial_mee[static_cast<std::size_t>(c)] = m[c];
    Eigen::Vector3d r, v;
    geo::mee_to_cartesian(m, mu, r, v);
    s.initial_rv = {r[0], r[1], r[2], v[0], v[1], v[2]};
  } else {
    const auto r = o.numbers("position_km", 3), v = o.numbers("velocity_kms", 3);
    const Eigen::Vector3d rr(r[0], r[1], r[2]), vv(v[0], v[1], v[2]);
    if (rr.norm() <= s.r_earth_km) o.fail("position_km", "is inside the central body");
    if (vv.squaredNorm() >= 2 * mu / rr.norm()) o.fail("velocity_kms", "gives an unbound (hyperbolic) orbit");
    if (rr.cross(vv).norm() == 0) o.fail("velocity_kms", "is parallel to position_km (rectilinear orbit)");
    s.initial_rv = {r[0], r[1], r[2], v[0], v[1], v[2]};
    const geo::Mee m = geo::cartesian_to_mee(rr, vv, mu);
    for (int c = 0; c < 6; ++c) s.initial_mee[static_cast<std::size_t>(c)] = m[c];
  }
  o.reject_unknown();
}

// GEO (radius_km, eq. 4.16b / 4.26a) or any orbit, the final longitude free: MEE p_km, f,
// g, h, k (eq. 6.5c) or classical a_km, e, i_deg, raan_deg, argp_deg (converted to MEE).
void read_target_table(const ConfigReader& t, ManyRevSpec& s) {
  const bool geo = t.contains("radius_km"), mee = t.contains("p_km"), kep = t.contains("a_km");
  if (int(geo) + int(mee) + int(kep) != 1)
    t.fail_missing("radius_km", "give exactly one of radius_km (GEO), p_km (MEE elements) or a_km (classical)");
  if (geo) {
    s.target_radius_km = t.number("radius_km", Bounds::positive());
    s.target_velocity_kms = t.number_or("velocity_kms", 0.0, Bounds::non_negative());
  } else if (mee) {
    // free: elements left out of the target (their rows of psi vanish), e.g. ["h", "k"]
    // for a target plane left open (sec. 6.2.6); a free element needs no value.
    const auto free = t.choices_or_empty("free", {"p", "f", "g", "h", "k"});
    constexpr const char* names[5] = {"p", "f", "g", "h", "k"};
    std::array<double, 5> m{};
    for (int i = 0; i < 5; ++i) {
      const std::string key = i == 0 ? "p_km" : names[i];
      const bool is_free = std::find(free.begin(), free.end(), names[i]) != free.end();
      s.target_free[static_cast<std::size_t>(i)] = is_free;
      if (is_free && t.contains(key)) t.fail(key, "is listed in " + t.key_path("free") + ": give one or the other");
      if (!is_free) m[static_cast<std::size_t>(i)] = i == 0 ? t.number(key, Bounds::positive()) : t.number(key);
    }
    if (s.target_free[0]) t.fail("free", "the semi-latus rectum p cannot be free");
    s.target_mee = m;
    if (m[1] * m[1] + m[2] * m[2] >= 1.0) t.fail("f", "f^2 + g^2 must be below 1 (an elliptic orbit)");
  } else {
    constexpr double d2r = M_PI / 180.0;
    const double a = t.number("a_km", Bounds::positive());
    const double e = t.number("e", Bounds{0.0, 1.0, false, true});
    const double i = t.number("i_deg", Bounds::closed(0.0, 179.0));
    const double raan = t.number_or("raan_deg", 0.0), argp = t.number_or("argp_deg", 0.0);
    if (a * (1 - e) <= s.r_earth_km) t.fail("a_km", "periapsis is below the central body's surface");
    const geo::Mee m = geo::classical_to_mee(a, e, i * d2r, raan * d2r, argp * d2r, 0.0);
    s.target_mee = std::array<double, 5>{m[0], m[1], m[2], m[3], m[4]};
  }
  if (s.target_mee && s.state != StateRep::mee)
    t.fail(mee ? "p_km" : "a_km", "a target orbit in elements needs transfer.state = \"mee\" (the Cartesian form "
                                  "targets GEO only)");
  t.reject_unknown();
}

void read_units_table(const ConfigReader& u, ManyRevSpec& s) {
  s.du_km = u.number_or("distance_km", s.du_km, Bounds::positive());
  s.time_factor = u.number_or("time_factor", s.time_factor, Bounds::positive());
  u.reject_unknown();
}

}  // namespace

ManyRevConfig parse_manyrev_config(std::string_view text, std::string source_name) {
  return parse_manyrev_config(parse_config_document(text, std::move(source_name)));
}

ManyRevConfig parse_manyrev_config(const ConfigDocument& doc) {
  ManyRevConfig c;
  c.source = doc.source;
  c.text = doc.provenance_text;
  const ConfigReader root(doc);
  auto& s = c.spec;
  read_problem_table(root.table("problem"), s);
  SpacecraftConfig sc;
  read_spacecraft(root.table("spacecraft"), sc);
  s.mass_kg = sc.mass_kg;
  s.thrust_n = sc.thrust_n;
  s.isp_s = sc.isp_s;
  read_transfer_table(root.table("transfer"), s, c.max_steps_per_stage);
  if (root.contains("earth") && root.contains("central_body"))
    root.table("central_body").fail("name", "give [central_body] or [earth], not both");
  if (auto e = root.optional_table("earth")) read_earth_table(*e, s);
  if (auto b = root.optional_table("central_body")) read_central_body_table(*b, s);
  if (auto p = root.optional_table("perturbations")) read_perturbations_table(*p, s);
  for (double* J : {&s.J3, &s.J4})  // a body's coefficient without a default, unused
    if (!std::isfinite(*J)) *J = 0.0;
  if (auto m = root.optional_table("moon")) read_moon_table(*m, s);
  if (auto t = root.optional_table("sun")) read_sun_table(*t, s);
  if (auto t = root.optional_table("eclipse")) read_eclipse_table(*t, s);
  read_initial_orbit(root.table("initial_orbit"), s);
  read_target_table(root.table("target"), s);
  if (auto u = root.optional_table("units")) read_units_table(*u, s);
  if (auto pc = root.optional_table("path_constraints")) read_path_constraints(*pc, s.path);
  if (auto g = root.optional_table("initial_guess")) {
    read_guess_controls(*g, c.initial_guess);
    c.pitch_law = g->one_of_or("pitch_law", "constant", {"constant", "decrease_inclination", "increase_inclination"});
    if (c.pitch_law != "constant" && g->contains("pitch_deg"))
      g->fail("pitch_deg", "the pitch law \"" + c.pitch_law + "\" sets the pitch itself");
    if (c.pitch_law != "constant" && !c.initial_guess.file.empty())
      g->fail("pitch_law", "a solution file (file) sets the controls itself");
    g->reject_unknown();
  }
  // A stiff apsis penalty (c_0 = 1e6) holds stages at their bound by feedback the
  // solver's bound on the gains cuts: with apsis bounds the gains are bounded only
  // where a stage's model is not convex (ddp::Options::bound_convex_gains), as the
  // penalty continuation is the default with them (spiral solve). Measured
  // (CHANGELOG.md): the 8-revolution test transfer converges in 193 iterations
  // instead of 1824 and Case E at 100 revolutions converges; without apsis bounds
  // the bound everywhere does better (the Mars transfer's eclipse-duration penalty).
  if (s.path.apsis()) c.solver.bound_convex_gains = false;
  // The penalty's default, Sigma = 1 (ddp::Options), weighs psi against an objective of
  // order one: the other kinds' masses are fractions of m_0. This kind's objective is in
  // the thrust-scaled mass unit of eq. 4.27, MU = T_max TU^2 / DU, in which m_0 is the
  // inverse of the nondimensional acceleration: 17.9 for the GTO transfer of Table 4.11
  // (0.25 N, 2000 kg), so that Sigma = 1 let the first steps trade psi for propellant
  // and the solve wandered off (||psi|| 0.05 -> 1.4, stuck at the minimum radius) where
  // Sigma = 10 (eq. 4.26b) converges. So Sigma starts at max(1, m_0 / MU) unless [solver]
  // sets `penalty`: the same weight against the objective as in the other kinds.
  c.solver.penalty = {std::max(1.0, s.mass_kg / manyrev_units(s).mu_kg)};
  if (auto o = root.optional_table("solver")) c.solver = read_solver_options(*o, c.solver);
  // Energy-to-fuel continuation (ManyRevProblem::set_energy_homotopy).
  if (auto h = root.optional_table("continuation")) c.energy_to_fuel = read_energy_to_fuel(*h);
  // `spiral search`: hops in the number of revolutions (search_config.hpp).
  if (auto t = root.optional_table("search")) c.search = read_manyrev_search(*t, s);
  root.reject_unknown();
  if (c.solver.penalty.size() != 1 && c.solver.penalty.size() != 5)
    throw ConfigError("solver.penalty", fmt::format("{} entries", c.solver.penalty.size()),
                      "expected one number or 5 (one per target constraint)", c.source);
  // A target time adds a sixth constraint: its penalty is the largest of the five.
  if (s.target_time_days && c.solver.penalty.size() == 5)
    c.solver.penalty.push_back(*std::max_element(c.solver.penalty.begin(), c.solver.penalty.end()));
  return c;
}

ManyRevConfig load_manyrev_config(const std::string& path) { return parse_manyrev_config(load_config_document(path)); }

}  // namespace spiral::problems
