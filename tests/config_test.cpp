// TOML configuration layer: the shipped configs, and one ConfigError per kind of bad input
// whose message names the key and the value as written.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "spiral/ddp/options.hpp"
#include "spiral/kinds/rendezvous/config.hpp"
#include "spiral/astro/ephemeris.hpp"

using namespace spiral::problems;
using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;

namespace {

// A valid rendezvous config; the tests below edit one line of it at a time.
const std::string kBase = R"([problem]
kind = "rendezvous"
name = "test"

[spacecraft]
mass_kg = 1000.0
thrust_n = 0.5
isp_s = 2000.0

[transfer]
departure_epoch = "2007-04-10T12:00:00"
tof_days = 348.79
stages = 40

[departure]
body = "emb"
position_km = [-140699693.0, -51614428.0, 980.0]
velocity_kms = [9.774596, -28.07828, 4.337725e-4]

[arrival]
body = "mars"
position_km = [-172682023.0, 176959469.0, 7948912.0]
velocity_kms = [-16.427384, -14.860506, 9.21486e-2]
)";

// The same with bodies only (states from the ephemeris).
const std::string kBodies = R"([problem]
kind = "rendezvous"

[spacecraft]
mass_kg = 1000
thrust_n = 0.5
isp_s = 2000

[transfer]
departure_epoch = "2007-04-10T12:00:00"
tof_days = 348.79
stages = 40

[departure]
body = "emb"

[arrival]
body = "mars"
)";

// `text` with the first occurrence of `from` replaced by `to` (which must occur).
std::string edit(std::string text, const std::string& from, const std::string& to) {
  const auto p = text.find(from);
  REQUIRE(p != std::string::npos);
  text.replace(p, from.size(), to);
  return text;
}

ConfigError error_of(const std::string& text) {
  try {
    parse_rendezvous_config(text, "test.toml");
  } catch (const ConfigError& e) {
    return e;
  }
  FAIL("no ConfigError for:\n" << text);
  throw std::logic_error("unreachable");
}

std::string message_of(const std::string& text) { return error_of(text).what(); }
RendezvousConfig c_of(const std::string& text) { return parse_rendezvous_config(text, "test.toml"); }

std::string source_dir() {
#ifdef SPIRAL_SOURCE_DIR
  return SPIRAL_SOURCE_DIR;
#else
  return ".";
#endif
}

// A fresh directory under the system temporary directory.
std::filesystem::path temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("spiral_config_test_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace

TEST_CASE("config: shipped earth_mars_2007.toml has the thesis' sec. 3.9 case", "[config]") {
  const std::string path = source_dir() + "/configs/earth_mars_2007.toml";
  const RendezvousConfig c = load_rendezvous_config(path);
  CHECK(c.source == path);
  CHECK_THAT(c.text, Contains("[spacecraft]"));
  CHECK(c.text == read_config_file(path));
  CHECK(c.kind == "rendezvous");
  CHECK(c.name == "earth_mars_2007");
  CHECK(c.spacecraft.mass_kg == 1000.0);
  CHECK(c.spacecraft.thrust_n == 0.5);
  CHECK(c.spacecraft.isp_s == 2000.0);
  CHECK(c.transfer.departure_epoch == "2007-04-10T12:00:00");
  CHECK(c.transfer.time_scale == "TDB");
  CHECK(c.transfer.departure.jd() == Approx(2454201.0).margin(1e-9));
  CHECK(c.transfer.tof_days == 348.79);
  CHECK(c.transfer.arrival().jd() == Approx(2454201.0 + 348.79).margin(1e-9));
  CHECK(c.transfer.stages == 40);
  CHECK(c.transfer.steps_per_stage == 1);
  CHECK(c.transfer.mu_sun_km3s2 == 1.32712440018e11);

  CHECK(c.departure.body == "emb");
  REQUIRE(c.departure.has_state());
  CHECK(*c.departure.position_km == Vec3(-140699693.0, -51614428.0, 980.0));
  CHECK(*c.departure.velocity_kms == Vec3(9.774596, -28.07828, 4.337725e-4));
  CHECK(c.departure.epoch.jd() == Approx(2454201.0).margin(1e-9));
  CHECK(c.arrival.body == "mars");
  REQUIRE(c.arrival.has_state());
  CHECK(*c.arrival.position_km == Vec3(-172682023.0, 176959469.0, 7948912.0));
  CHECK(*c.arrival.velocity_kms == Vec3(-16.427384, -14.860506, 9.21486e-2));
  CHECK(c.arrival.epoch.jd() == Approx(2454201.0 + 348.79).margin(1e-9));

  CHECK(c.initial_guess.throttle == 0.0);
  CHECK(c.initial_guess.yaw_deg == 0.0);
  CHECK(c.initial_guess.pitch_deg == 0.0);
  CHECK(c.initial_guess.file.empty());
  // The shipped [solver] table: Sigma = 10 I (eq. 3.8), the tuning that reaches the
  // thesis' optimum (Table 3.1/3.2) from a coast; the rest are defaults.
  const spiral::ddp::Options defaults;
  CHECK(c.solver.max_iterations == 1000);
  CHECK(c.solver.penalty == std::vector<double>{10.0});
  CHECK(c.solver.trust_region_initial == 0.1);
  CHECK(c.solver.feasibility_tolerance == defaults.feasibility_tolerance);
}

TEST_CASE("config: shipped earth_mars_2007_erfa.toml uses bodies only", "[config]") {
  const RendezvousConfig c =
      load_rendezvous_config(source_dir() + "/configs/earth_mars_2007_erfa.toml");
  CHECK(c.name == "earth_mars_2007_erfa");
  CHECK(c.spacecraft.mass_kg == 1000.0);
  CHECK(c.spacecraft.thrust_n == 0.5);
  CHECK(c.spacecraft.isp_s == 2000.0);
  CHECK(c.transfer.departure.jd() == Approx(2454201.0).margin(1e-9));
  CHECK(c.transfer.tof_days == 348.79);
  CHECK(c.transfer.stages == 40);
  CHECK(c.departure.body == "emb");
  CHECK_FALSE(c.departure.has_state());
  CHECK_FALSE(c.departure.velocity_kms.has_value());
  CHECK(c.arrival.body == "mars");
  CHECK_FALSE(c.arrival.has_state());
  CHECK(c.arrival.epoch.jd() == Approx(2454201.0 + 348.79).margin(1e-9));
}

TEST_CASE("config: the base text is valid, with defaults for optional keys", "[config]") {
  const RendezvousConfig c = parse_rendezvous_config(kBase, "test.toml");
  CHECK(c.transfer.time_scale == "TDB");
  CHECK(c.transfer.steps_per_stage == 2);
  CHECK(c.transfer.mu_sun_km3s2 == 1.32712440018e11);
  CHECK(c.initial_guess.throttle == 0.0);
  CHECK(c.solver.trust_region_initial == spiral::ddp::Options{}.trust_region_initial);
  // Integers are numbers.
  const RendezvousConfig b = parse_rendezvous_config(kBodies, "bodies.toml");
  CHECK(b.spacecraft.mass_kg == 1000.0);
  CHECK(b.spacecraft.isp_s == 2000.0);
  CHECK(b.name.empty());
}

TEST_CASE("config: unknown keys are refused, with a suggestion when close", "[config]") {
  SECTION("top level") {
    CHECK(message_of(kBase + "\n[solvr]\nmax_iterations = 5\n") ==
          "config error: solvr: unknown key (did you mean 'solver'?)");
  }
  SECTION("top level, far from every key") {
    CHECK(message_of(kBase + "\n[plotting]\ncolor = 1\n") == "config error: plotting: unknown key");
  }
  SECTION("a key written above its table header") {
    CHECK(message_of("mass_kg = 5\n" + kBase) ==
          "config error: mass_kg: unknown key (did you mean 'spacecraft.mass_kg'?)");
  }
  SECTION("nested, in place of a required key") {
    const ConfigError e = error_of(edit(kBase, "thrust_n = 0.5", "thrust = 0.5"));
    CHECK(std::string(e.what()) ==
          "config error: spacecraft.thrust: unknown key (did you mean 'thrust_n'?)");
    CHECK(e.key == "spacecraft.thrust");
    CHECK(e.line == 7);
  }
  SECTION("nested, in addition to the known keys") {
    CHECK(message_of(edit(kBase, "isp_s = 2000.0", "isp_s = 2000.0\ncolour = \"red\"")) ==
          "config error: spacecraft.colour: unknown key");
    CHECK(message_of(edit(kBase, "tof_days = 348.79", "tof_days = 348.79\nstage = 4")) ==
          "config error: transfer.stage: unknown key (did you mean 'stages'?)");
  }
  SECTION("in an optional table") {
    CHECK(message_of(kBase + "\n[solver]\nmax_iteration = 5\n") ==
          "config error: solver.max_iteration: unknown key (did you mean 'max_iterations'?)");
    CHECK(message_of(kBase + "\n[initial_guess]\nthrotle = 0.5\n") ==
          "config error: initial_guess.throtle: unknown key (did you mean 'throttle'?)");
  }
  SECTION("two levels deep") {
    CHECK(message_of(kBase + "\n[departure.extra]\nfoo = 1\n") ==
          "config error: departure.extra: unknown key");
    CHECK(message_of(edit(kBase, "[arrival]", "[arrival]\nopts = { x = 1 }")) ==
          "config error: arrival.opts: unknown key");
  }
}

TEST_CASE("config: missing required keys and tables", "[config]") {
  CHECK(message_of(edit(kBase, "thrust_n = 0.5\n", "")) ==
        "config error: spacecraft.thrust_n: missing (required)");
  CHECK(message_of(edit(kBase, "stages = 40\n", "")) ==
        "config error: transfer.stages: missing (required)");
  CHECK(message_of(edit(kBase, "departure_epoch = \"2007-04-10T12:00:00\"\n", "")) ==
        "config error: transfer.departure_epoch: missing (required)");
  CHECK(message_of(edit(kBase, "kind = \"rendezvous\"\n", "")) ==
        "config error: problem.kind: missing (required)");
  CHECK(message_of(edit(kBase, "[spacecraft]\nmass_kg = 1000.0\nthrust_n = 0.5\nisp_s = 2000.0\n",
                        "")) == "config error: spacecraft: missing (required)");
  const ConfigError e = error_of(edit(kBase, "mass_kg = 1000.0\n", ""));
  CHECK(e.key == "spacecraft.mass_kg");
  CHECK(e.value.empty());
}

TEST_CASE("config: wrong types", "[config]") {
  SECTION("string for an integer") {
    const ConfigError e = error_of(edit(kBase, "stages = 40", "stages = \"forty\""));
    CHECK(std::string(e.what()) == "config error: transfer.stages = \"forty\": expected an integer");
    CHECK(e.key == "transfer.stages");
    CHECK(e.value == "\"forty\"");
    CHECK(e.reason == "expected an integer");
  }
  SECTION("string for a number") {
    CHECK(message_of(edit(kBase, "mass_kg = 1000.0", "mass_kg = \"1000\"")) ==
          "config error: spacecraft.mass_kg = \"1000\": expected a number");
    CHECK(message_of(edit(kBase, "mass_kg = 1000.0", "mass_kg = true")) ==
          "config error: spacecraft.mass_kg = true: expected a number");
  }
  SECTION("float for an integer") {
    CHECK(message_of(edit(kBase, "stages = 40", "stages = 40.5")) ==
          "config error: transfer.stages = 40.5: expected an integer");
    CHECK(message_of(edit(kBase, "stages = 40", "stages = 40.0")) ==
          "config error: transfer.stages = 40.0: expected an integer");
  }
  SECTION("arrays of the wrong length or element type") {
    CHECK(message_of(edit(kBase, "position_km = [-140699693.0, -51614428.0, 980.0]",
                          "position_km = [1.0, 2.0]")) ==
          "config error: departure.position_km = [1.0, 2.0]: expected an array of 3 numbers");
    CHECK(message_of(edit(kBase, "velocity_kms = [9.774596, -28.07828, 4.337725e-4]",
                          "velocity_kms = [1, 2, 3, 4]")) ==
          "config error: departure.velocity_kms = [1, 2, 3, 4]: expected an array of 3 numbers");
    CHECK(message_of(edit(kBase, "velocity_kms = [9.774596, -28.07828, 4.337725e-4]",
                          "velocity_kms = [1, \"2\", 3]")) ==
          "config error: departure.velocity_kms = [1, \"2\", 3]: expected an array of 3 numbers");
    CHECK(message_of(edit(kBase, "position_km = [-140699693.0, -51614428.0, 980.0]",
                          "position_km = 5")) ==
          "config error: departure.position_km = 5: expected an array of 3 numbers");
  }
  SECTION("string, boolean and table keys") {
    CHECK(message_of(edit(kBase, "body = \"emb\"", "body = 3")) ==
          "config error: departure.body = 3: expected a string");
    CHECK(message_of(kBase + "\n[solver]\nupdate_multipliers = 1\n") ==
          "config error: solver.update_multipliers = 1: expected a boolean (true or false)");
    CHECK(message_of("solver = 3\n" + kBase) == "config error: solver = 3: expected a table");
  }
  SECTION("integers are accepted as numbers, with an integer array too") {
    const RendezvousConfig c = parse_rendezvous_config(
        edit(edit(kBase, "thrust_n = 0.5", "thrust_n = 1"), "position_km = [-140699693.0",
             "position_km = [-140699693"),
        "t.toml");
    CHECK(c.spacecraft.thrust_n == 1.0);
    CHECK((*c.departure.position_km)(0) == -140699693.0);
  }
}

TEST_CASE("config: numeric checks", "[config]") {
  SECTION("non-positive spacecraft and transfer values") {
    const ConfigError e = error_of(edit(kBase, "mass_kg = 1000.0", "mass_kg = -5"));
    CHECK(std::string(e.what()) == "config error: spacecraft.mass_kg = -5: must be positive");
    CHECK(e.value == "-5");
    CHECK(e.source == "test.toml");
    CHECK(e.line == 6);
    CHECK(e.column == 11);
    CHECK(message_of(edit(kBase, "thrust_n = 0.5", "thrust_n = 0.0")) ==
          "config error: spacecraft.thrust_n = 0.0: must be positive");
    CHECK(message_of(edit(kBase, "isp_s = 2000.0", "isp_s = -2e3")) ==
          "config error: spacecraft.isp_s = -2e3: must be positive");
    CHECK(message_of(edit(kBase, "tof_days = 348.79", "tof_days = 0")) ==
          "config error: transfer.tof_days = 0: must be positive");
    CHECK(message_of(edit(kBase, "tof_days = 348.79", "tof_days = 348.79\nmu_sun_km3s2 = -1")) ==
          "config error: transfer.mu_sun_km3s2 = -1: must be positive");
  }
  SECTION("integers at least 1") {
    CHECK(message_of(edit(kBase, "stages = 40", "stages = 0")) ==
          "config error: transfer.stages = 0: must be at least 1");
    CHECK(message_of(edit(kBase, "stages = 40", "stages = 40\nsteps_per_stage = -2")) ==
          "config error: transfer.steps_per_stage = -2: must be in [1, 1000]");
    CHECK_THAT(message_of(edit(kBase, "stages = 40", "stages = 3000000000")),
               StartsWith("config error: transfer.stages = 3000000000: must be in [") &&
                   Contains("2147483647]"));
  }
  SECTION("throttle in [0, 1]") {
    CHECK(message_of(kBase + "\n[initial_guess]\nthrottle = 1.5\n") ==
          "config error: initial_guess.throttle = 1.5: must be in [0, 1]");
    CHECK(message_of(kBase + "\n[initial_guess]\nthrottle = -0.1\n") ==
          "config error: initial_guess.throttle = -0.1: must be in [0, 1]");
  }
  SECTION("nan and inf are refused everywhere") {
    CHECK(message_of(edit(kBase, "mass_kg = 1000.0", "mass_kg = nan")) ==
          "config error: spacecraft.mass_kg = nan: must be finite");
    CHECK(message_of(edit(kBase, "tof_days = 348.79", "tof_days = inf")) ==
          "config error: transfer.tof_days = inf: must be finite");
    CHECK(message_of(kBase + "\n[initial_guess]\nyaw_deg = -inf\n") ==
          "config error: initial_guess.yaw_deg = -inf: must be finite");
    CHECK(message_of(edit(kBase, "position_km = [-140699693.0, -51614428.0, 980.0]",
                          "position_km = [1.0, nan, 0.0]")) ==
          "config error: departure.position_km = [1.0, nan, 0.0]: entries must be finite");
    CHECK(message_of(kBase + "\n[solver]\nfeasibility_tolerance = nan\n") ==
          "config error: solver.feasibility_tolerance = nan: must be finite");
    CHECK(message_of(kBase + "\n[solver]\npenalty = [1.0, +inf]\n") ==
          "config error: solver.penalty = [1.0, +inf]: entries must be finite");
  }
  SECTION("a zero position") {
    CHECK(message_of(edit(kBase, "position_km = [-140699693.0, -51614428.0, 980.0]",
                          "position_km = [0, 0, 0]")) ==
          "config error: departure.position_km = [0, 0, 0]: must not be the zero vector");
  }
}

TEST_CASE("config: problem kind, epochs and time scales", "[config]") {
  CHECK(message_of(edit(kBase, "kind = \"rendezvous\"", "kind = \"flyby\"")) ==
        "config error: problem.kind = \"flyby\": must be one of rendezvous");
  CHECK(message_of(edit(kBase, "stages = 40", "stages = 40\ntime_scale = \"GPS\"")) ==
        "config error: transfer.time_scale = \"GPS\": must be one of TDB, TT, TAI, UTC");

  const ConfigError e = error_of(edit(kBase, "\"2007-04-10T12:00:00\"", "\"2007-13-45\""));
  CHECK_THAT(e.what(), StartsWith("config error: transfer.departure_epoch = \"2007-13-45\": "));
  CHECK(e.key == "transfer.departure_epoch");
  CHECK(e.value == "\"2007-13-45\"");
  CHECK_THAT(message_of(edit(kBase, "\"2007-04-10T12:00:00\"", "\"10 April 2007\"")),
             StartsWith("config error: transfer.departure_epoch = \"10 April 2007\": "));

  SECTION("other time scales move the TDB epoch by about a minute") {
    const RendezvousConfig tt = parse_rendezvous_config(
        edit(kBase, "stages = 40", "stages = 40\ntime_scale = \"UTC\""), "t.toml");
    CHECK(tt.transfer.time_scale == "UTC");
    // TDB - UTC in 2007: 33 leap seconds + 32.184 s.
    CHECK((tt.transfer.departure.jd() - 2454201.0) * 86400.0 == Approx(65.184).margin(0.01));
  }
  SECTION("an unquoted TOML local date-time is taken as the epoch's text") {
    const RendezvousConfig c = parse_rendezvous_config(
        edit(kBase, "\"2007-04-10T12:00:00\"", "2007-04-10T12:00:00"), "t.toml");
    CHECK(c.transfer.departure_epoch == "2007-04-10T12:00:00");
    CHECK(c.transfer.departure.jd() == Approx(2454201.0).margin(1e-9));
    CHECK_THAT(message_of(edit(kBase, "\"2007-04-10T12:00:00\"", "2007-04-10T12:00:00Z")),
               StartsWith("config error: transfer.departure_epoch = 2007-04-10T12:00:00Z: "
                          "time-zone offsets are not supported"));
    CHECK(message_of(edit(kBase, "\"2007-04-10T12:00:00\"", "20070410")) ==
          "config error: transfer.departure_epoch = 20070410: expected a string");
  }
}

TEST_CASE("config: bodies and boundary states", "[config]") {
  SECTION("unknown body") {
    const ConfigError e = error_of(edit(kBase, "body = \"mars\"", "body = \"pluto\""));
    CHECK_THAT(e.what(), StartsWith("config error: arrival.body = \"pluto\": unknown body"));
    CHECK(e.key == "arrival.body");
  }
  SECTION("bodies are case-insensitive and stored in lower case") {
    const RendezvousConfig c =
        parse_rendezvous_config(edit(kBodies, "body = \"mars\"", "body = \"Mars\""), "t.toml");
    CHECK(c.arrival.body == "mars");
  }
  SECTION("position without velocity, and the reverse") {
    CHECK(message_of(edit(kBase, "velocity_kms = [9.774596, -28.07828, 4.337725e-4]\n", "")) ==
          "config error: departure.velocity_kms: missing (required with departure.position_km)");
    CHECK(message_of(edit(kBase, "position_km = [-172682023.0, 176959469.0, 7948912.0]\n", "")) ==
          "config error: arrival.position_km: missing (required with arrival.velocity_kms)");
    CHECK(message_of(edit(kBase, "velocity_kms = [9.774596", "velocity = [9.774596")) ==
          "config error: departure.velocity: unknown key (did you mean 'velocity_kms'?)");
  }
  SECTION("neither a body nor a state") {
    CHECK_THAT(message_of(edit(kBodies, "body = \"emb\"\n", "")),
               StartsWith("config error: departure.body: missing ("));
  }
  SECTION("explicit state without a body") {
    const RendezvousConfig c = parse_rendezvous_config(edit(kBase, "body = \"emb\"\n", ""), "t");
    CHECK(c.departure.body.empty());
    CHECK(c.departure.has_state());
  }
  SECTION("epochs outside the ephemeris of a body") {
    const Epoch first = ephemeris_first_epoch("emb");
    const std::string early = format_epoch_tdb(first.plus_days(-10.0));
    const std::string text = edit(kBodies, "2007-04-10T12:00:00", early);
    const ConfigError e = error_of(text);
    CHECK_THAT(e.what(), StartsWith("config error: transfer.departure_epoch = \"" + early + "\": "));
    CHECK_THAT(e.what(), Contains("outside the ephemeris of 'emb'"));
    CHECK(e.key == "transfer.departure_epoch");

    // With explicit states the body is a label and its ephemeris range does not matter.
    const std::string labelled = edit(kBase, "2007-04-10T12:00:00", early);
    CHECK_NOTHROW(parse_rendezvous_config(labelled, "t"));

    const Epoch last = ephemeris_last_epoch("mars");
    const double tof = std::ceil(last.jd() - 2454201.0) + 10.0;
    const std::string tof_text = std::to_string(static_cast<long long>(tof)) + ".0";
    const ConfigError a = error_of(edit(kBodies, "tof_days = 348.79", "tof_days = " + tof_text));
    CHECK_THAT(a.what(), StartsWith("config error: transfer.tof_days = " + tof_text + ": arrival"));
    CHECK_THAT(a.what(), Contains("outside the ephemeris of 'mars'"));
  }
}

TEST_CASE("config: syntax errors and unreadable files", "[config]") {
  SECTION("TOML syntax error: file, line, column") {
    const ConfigError e = error_of(edit(kBase, "mass_kg = 1000.0", "mass_kg = = 1000.0"));
    CHECK(e.key.empty());
    CHECK(e.source == "test.toml");
    CHECK(e.line == 6);
    CHECK(e.column == 11);
    CHECK_THAT(e.what(), StartsWith("config error: test.toml:6:11: "));
    CHECK(e.reason.size() > 5);
  }
  SECTION("duplicate keys are a syntax error") {
    CHECK_THAT(message_of(edit(kBase, "stages = 40", "stages = 40\nstages = 41")),
               StartsWith("config error: test.toml:14:"));
  }
  SECTION("nonexistent file") {
    const std::string path = "/nonexistent/dir/none.toml";
    try {
      load_rendezvous_config(path);
      FAIL("no ConfigError");
    } catch (const ConfigError& e) {
      CHECK_THAT(e.what(), StartsWith("config error: " + path + ": cannot open file"));
      CHECK_THAT(e.what(), Contains("No such file"));
    }
  }
  SECTION("syntax error in a file names the file") {
    const auto dir = temp_dir("syntax");
    const auto path = (dir / "bad.toml").string();
    std::ofstream(path) << "[problem]\nkind = \"rendezvous\n";
    try {
      load_rendezvous_config(path);
      FAIL("no ConfigError");
    } catch (const ConfigError& e) {
      CHECK_THAT(e.what(), StartsWith("config error: " + path + ":2:"));
      CHECK(e.line == 2);
    }
    std::filesystem::remove_all(dir);
  }
}

TEST_CASE("config: initial guess", "[config]") {
  const RendezvousConfig c = parse_rendezvous_config(
      kBase + "\n[initial_guess]\nthrottle = 1\nyaw_deg = 90\npitch_deg = -12.5\n", "t");
  CHECK(c.initial_guess.throttle == 1.0);
  CHECK(c.initial_guess.yaw_deg == 90.0);
  CHECK(c.initial_guess.pitch_deg == -12.5);

  CHECK_THAT(message_of(kBase + "\n[initial_guess]\nfile = \"no_such_solution.json\"\n"),
             StartsWith("config error: initial_guess.file = \"no_such_solution.json\": no such file"));

  // A relative file is found next to the config.
  const auto dir = temp_dir("guess");
  std::ofstream(dir / "guess.json") << "{}\n";
  std::ofstream(dir / "c.toml") << kBase << "\n[initial_guess]\nfile = \"guess.json\"\n";
  const RendezvousConfig g = load_rendezvous_config((dir / "c.toml").string());
  CHECK(std::filesystem::equivalent(g.initial_guess.file, dir / "guess.json"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("config: initial_guess.revolutions", "[config]") {
  const auto with_guess = [](const std::string& lines) { return kBase + "\n[initial_guess]\n" + lines + "\n"; };
  CHECK(!c_of(kBase).initial_guess.revolutions);
  CHECK(c_of(with_guess("revolutions = 3")).initial_guess.revolutions == 3);
  CHECK(c_of(with_guess("revolutions = 0")).initial_guess.revolutions == 0);
  for (const auto& [lines, message] : std::vector<std::pair<std::string, std::string>>{
           {"revolutions = -2", "initial_guess.revolutions = -2: must be non-negative"},
           {"revolutions = nan", "initial_guess.revolutions = nan: expected an integer"},
           {"revolutions = 2.0", "initial_guess.revolutions = 2.0: expected an integer"},
           {"revolutions = \"2\"", "initial_guess.revolutions = \"2\": expected an integer"},
           {"revolutions = 2\nthrottle = 0.5",
            "initial_guess.throttle = 0.5: not with initial_guess.revolutions (that guess chooses its own controls)"},
           {"revolution = 2", "initial_guess.revolution: unknown key (did you mean 'revolutions'?)"}}) {
    INFO(lines);
    CHECK(message_of(with_guess(lines)) == "config error: " + message);
  }
}

TEST_CASE("config: [solver] fills ddp::Options and is validated", "[config]") {
  const RendezvousConfig c = parse_rendezvous_config(kBase + R"(
[solver]
max_iterations = 300
time_limit_s = 60        # an integer for a number
feasibility_tolerance = 1e-7
optimality_tolerance = 1e-8
trust_region_initial = 0.2
trust_region_min = 1e-9
trust_region_max = 5
trust_region_kappa = 0.25
trust_region_epsilon = 0.4
penalty = [1, 2, 3, 4, 5, 6.5]
threads = 2
update_multipliers = false
max_stall_iterations = 7
warm_start_penalty = 1e4
bound_convex_gains = false
)",
                                                     "t");
  const spiral::ddp::Options& o = c.solver;
  CHECK(o.max_iterations == 300);
  CHECK(o.time_limit_s == 60.0);
  CHECK(o.feasibility_tolerance == 1e-7);
  CHECK(o.optimality_tolerance == 1e-8);
  CHECK(o.trust_region_initial == 0.2);
  CHECK(o.trust_region_min == 1e-9);
  CHECK(o.trust_region_max == 5.0);
  CHECK(o.trust_region_kappa == 0.25);
  CHECK(o.trust_region_epsilon == 0.4);
  CHECK(o.penalty == std::vector<double>{1, 2, 3, 4, 5, 6.5});
  CHECK(o.threads == 2);
  CHECK_FALSE(o.update_multipliers);
  CHECK(o.max_stall_iterations == 7);
  CHECK(o.warm_start_penalty == 1e4);
  CHECK(parse_rendezvous_config(kBase, "t").solver.warm_start_penalty == 0.0);  // off unless asked
  CHECK_FALSE(o.bound_convex_gains);
  CHECK(parse_rendezvous_config(kBase, "t").solver.bound_convex_gains);  // the library's default

  CHECK(parse_rendezvous_config(kBase + "\n[solver]\npenalty = 10\n", "t").solver.penalty ==
        std::vector<double>{10.0});
  CHECK(parse_rendezvous_config(kBase + "\n[solver]\ncontrol_scaling = [1, 0.1, 0.1]\n", "t").solver.control_scaling ==
        std::vector<double>{1.0, 0.1, 0.1});
  CHECK(parse_rendezvous_config(kBase, "t").solver.control_scaling.empty());

  SECTION("Options::validate messages land on the key, with the value as written") {
    CHECK(message_of(kBase + "\n[solver]\nmax_iterations = 0\n") ==
          "config error: solver.max_iterations = 0: must be at least 1");
    CHECK(message_of(kBase + "\n[solver]\ntrust_region_kappa = 1.5\n") ==
          "config error: solver.trust_region_kappa = 1.5: must be in (0, 1)");
    CHECK(message_of(kBase + "\n[solver]\ntrust_region_epsilon = 0\n") ==
          "config error: solver.trust_region_epsilon = 0: must be in (0, 1)");
    CHECK(message_of(kBase + "\n[solver]\noptimality_tolerance = -1e-9\n") ==
          "config error: solver.optimality_tolerance = -1e-9: must be finite and positive");
    CHECK(message_of(kBase + "\n[solver]\npenalty = [1.0, -1.0]\n") ==
          "config error: solver.penalty = [1.0, -1.0]: entry 1 (-1) must be finite and "
          "non-negative");
    CHECK(message_of(kBase + "\n[solver]\nwarm_start_penalty = -5\n") ==
          "config error: solver.warm_start_penalty = -5: must be 0 (off) or positive, at most penalty_max (1e+06)");
    CHECK(message_of(kBase + "\n[solver]\npenalty = -2\n") ==
          "config error: solver.penalty = -2: must be finite and non-negative");
    CHECK(message_of(kBase + "\n[solver]\npenalty = []\n") ==
          "config error: solver.penalty = []: must have at least one entry");
    CHECK(message_of(kBase + "\n[solver]\ncontrol_scaling = [1.0, 0.0, 0.1]\n") ==
          "config error: solver.control_scaling = [1.0, 0.0, 0.1]: entry 1 (0) must be finite and "
          "positive");
    CHECK(message_of(kBase + "\n[solver]\nthreads = -1\n") ==
          "config error: solver.threads = -1: must be non-negative (0: chosen from the problem size)");
    CHECK(message_of(kBase + "\n[solver]\npenalty_growth = 0.5\n") ==
          "config error: solver.penalty_growth = 0.5: must be finite and at least 1 (1: constant penalty)");
    CHECK(message_of(kBase + "\n[solver]\npenalty_growt = 2\n") ==
          "config error: solver.penalty_growt: unknown key (did you mean 'penalty_growth'?)");
    CHECK(message_of(kBase + "\n[solver]\nmax_stall_iterations = 0\n") ==
          "config error: solver.max_stall_iterations = 0: must be at least 1");
    CHECK(message_of(kBase + "\n[solver]\ntime_limit_s = -1\n") ==
          "config error: solver.time_limit_s = -1: must be finite and non-negative (0: no limit)");
    CHECK(message_of(kBase + "\n[solver]\ntrust_region_max = 0.01\n") ==
          "config error: solver.trust_region_max = 0.01: must be finite and at least "
          "trust_region_initial (0.1)");
    // The option blamed is not in the file: its default value is quoted.
    CHECK(message_of(kBase + "\n[solver]\ntrust_region_min = 1\n") ==
          "config error: solver.trust_region_initial = 0.1 (default): must be finite and at "
          "least trust_region_min (1)");
  }
  SECTION("types") {
    CHECK(message_of(kBase + "\n[solver]\nmax_iterations = 10.5\n") ==
          "config error: solver.max_iterations = 10.5: expected an integer");
    CHECK(message_of(kBase + "\n[solver]\npenalty = \"big\"\n") ==
          "config error: solver.penalty = \"big\": expected a number or an array of numbers");
  }
}

TEST_CASE("config: ConfigReader on its own", "[config]") {
  const std::string text = R"(a = 1
b = 2.5
s = "x"
list = [1, 2, 3]
[t]
u = 3
[t.deep]
v = 4
)";
  const toml::table doc = parse_toml(text, "r.toml");
  SECTION("reading everything passes reject_unknown") {
    ConfigReader r(doc, "r.toml", text);
    CHECK(r.integer("a") == 1);
    CHECK(r.number("a") == 1.0);
    CHECK(r.number("b") == 2.5);
    CHECK(r.string("s") == "x");
    CHECK(r.numbers("list").size() == 3);
    CHECK(r.number_or("absent", 7.0) == 7.0);
    CHECK(r.string_or("absent2", "d") == "d");
    CHECK_FALSE(r.optional_table("absent3").has_value());
    const ConfigReader t = r.table("t");
    CHECK(t.path() == "t");
    CHECK(t.integer64("u") == 3);
    CHECK(t.table("deep").integer("v") == 4);
    CHECK_NOTHROW(r.reject_unknown());
  }
  SECTION("an unread key at depth 2 is reported with its full path") {
    ConfigReader r(doc, "r.toml", text);
    (void)r.integer("a");
    (void)r.number("b");
    (void)r.string("s");
    (void)r.numbers("list", 3);
    const ConfigReader t = r.table("t");
    (void)t.integer("u");
    (void)t.table("deep");
    try {
      r.reject_unknown();
      FAIL("no ConfigError");
    } catch (const ConfigError& e) {
      CHECK(std::string(e.what()) == "config error: t.deep.v: unknown key");
      CHECK(e.line == 8);
    }
  }
  SECTION("the first unknown key in the file is reported") {
    ConfigReader r(doc, "r.toml", text);
    (void)r.table("t");
    try {
      r.reject_unknown();
      FAIL("no ConfigError");
    } catch (const ConfigError& e) {
      CHECK(e.key == "a");
    }
  }
  SECTION("checks") {
    ConfigReader r(doc, "r.toml", text);
    CHECK_THROWS_WITH(r.number("b", Bounds::closed(0, 1)),
                      "config error: b = 2.5: must be in [0, 1]");
    CHECK_THROWS_WITH(r.integer("a", Bounds::at_least(2)), "config error: a = 1: must be at least 2");
    CHECK_THROWS_WITH(r.one_of("s", {"y", "z"}), "config error: s = \"x\": must be one of y, z");
    CHECK_THROWS_WITH(r.numbers("list", 2), "config error: list = [1, 2, 3]: expected an array of 2 numbers");
    CHECK_THROWS_WITH(r.numbers("list", 3, Bounds::at_least(2)),
                      "config error: list = [1, 2, 3]: entries must be at least 2");
    CHECK_THROWS_WITH(r.integer("b"), "config error: b = 2.5: expected an integer");
    CHECK_THROWS_WITH(r.boolean("missing"), "config error: missing: missing (required)");
  }
  SECTION("values are quoted from the text; without it they are re-formatted") {
    const ConfigReader with_text(doc, "r.toml", text);
    CHECK(with_text.written("list") == "[1, 2, 3]");
    const ConfigReader without(doc, "r.toml");
    CHECK(without.written("s") == "\"x\"");
    CHECK(without.written("a") == "1");
    CHECK(without.written("nope").empty());
    // A value spanning lines is re-formatted on one line.
    const std::string multi = "p = [1,\n  2]\nq = \"\"\"two\nlines\"\"\"\n";
    const toml::table mdoc = parse_toml(multi, "m.toml");
    const ConfigReader m(mdoc, "m.toml", multi);
    CHECK(m.written("p").find('\n') == std::string::npos);
    CHECK_THAT(m.written("p"), Contains("1") && Contains("2"));
    CHECK(m.written("q") == "\"two\\nlines\"");
  }
}

TEST_CASE("config: closest_key suggestions", "[config]") {
  const std::vector<std::string> keys = {"mass_kg", "thrust_n", "isp_s"};
  CHECK(closest_key("thrust", keys) == "thrust_n");
  CHECK(closest_key("mass", keys) == "mass_kg");
  CHECK(closest_key("Mass_KG", keys) == "mass_kg");
  CHECK(closest_key("isp", keys) == "isp_s");
  CHECK(closest_key("masss_kg", keys) == "mass_kg");
  CHECK(closest_key("thrust_m", keys) == "thrust_n");
  CHECK(closest_key("colour", keys).empty());
  CHECK(closest_key("x", {"y"}).empty());
  CHECK(closest_key("trust_region_mn", {"trust_region_min", "trust_region_max"}) ==
        "trust_region_min");
}

TEST_CASE("ddp::Options::validate, to_string and brief_report", "[config][ddp]") {
  using spiral::ddp::Options;
  using spiral::ddp::Summary;
  using spiral::ddp::Termination;
  CHECK(Options{}.validate().empty());
  Options o;
  o.trust_region_kappa = 1.0;
  CHECK(o.validate() == "trust_region_kappa = 1: must be in (0, 1)");
  o = Options{};
  o.penalty = {1.0, std::nan("")};
  CHECK(o.validate() == "penalty = [1, nan]: entry 1 (nan) must be finite and non-negative");
  o = Options{};
  o.control_scaling = {1.0, 0.0, 0.1};
  CHECK(o.validate() == "control_scaling = [1, 0, 0.1]: entry 1 (0) must be finite and positive");
  o = Options{};
  o.trust_region_min = 0.0;
  CHECK(o.validate() == "trust_region_min = 0: must be finite and positive");
  o = Options{};
  o.feasibility_tolerance = std::numeric_limits<double>::infinity();
  CHECK(o.validate() == "feasibility_tolerance = inf: must be finite and positive");

  CHECK(std::string(to_string(Termination::Converged)) == "converged");
  CHECK(std::string(to_string(Termination::IterationLimit)) == "iteration_limit");
  CHECK(std::string(to_string(Termination::TimeLimit)) == "time_limit");
  CHECK(std::string(to_string(Termination::Stalled)) == "stalled");
  CHECK(std::string(to_string(Termination::NumericalFailure)) == "numerical_failure");
  CHECK(std::string(to_string(Termination::LocallyInfeasible)) == "locally_infeasible");
  o = Options{};
  o.penalty_growth = 0.5;
  CHECK(o.validate() == "penalty_growth = 0.5: must be finite and at least 1 (1: constant penalty)");
  o = Options{};
  o.penalty = {10.0};
  o.penalty_max = 5.0;
  CHECK(o.validate() == "penalty_max = 5: must be finite and at least every penalty entry (10)");
  o = Options{};
  o.penalty_decrease = 1.0;
  CHECK(o.validate() == "penalty_decrease = 1: must be in (0, 1)");
  o = Options{};
  o.warm_start_penalty = -1.0;
  CHECK(o.validate() == "warm_start_penalty = -1: must be 0 (off) or positive, at most penalty_max (1e+06)");
  o.warm_start_penalty = 1e7;
  CHECK(o.validate() == "warm_start_penalty = 1e+07: must be 0 (off) or positive, at most penalty_max (1e+06)");
  o.warm_start_penalty = std::nan("");
  CHECK_THAT(o.validate(), Catch::StartsWith("warm_start_penalty = nan"));
  o = Options{};
  o.penalty_check_iterations = 0;
  CHECK(o.validate() == "penalty_check_iterations = 0: must be at least 1");
  o = Options{};
  o.infeasibility_checks = 0;
  CHECK(o.validate() == "infeasibility_checks = 0: must be at least 1");
  o = Options{};
  o.parallel_work_per_thread_s = -1.0;
  CHECK(o.validate() == "parallel_work_per_thread_s = -1: must be finite and non-negative");

  Summary s;
  s.termination = Termination::Converged;
  s.iterations = 42;
  s.accepted_iterations = 40;
  s.objective = -603.29;
  s.message = "ok";
  const std::string r = s.brief_report();
  CHECK_THAT(r, StartsWith("DDP converged after 42 iterations (40 accepted)"));
  CHECK_THAT(r, Contains("-603.29"));
  CHECK_THAT(r, Contains(": ok"));
}

TEST_CASE("config: [transfer] objective = \"time\" and tof_max_days", "[config]") {
  const std::string time = edit(kBodies, "stages = 40", "stages = 40\nobjective = \"time\"\ntof_max_days = 900.0");
  SECTION("the default is mass; time reads tof_max_days") {
    CHECK(parse_rendezvous_config(kBodies, "t").transfer.objective == "mass");
    const RendezvousConfig c = parse_rendezvous_config(time, "t");
    CHECK(c.transfer.objective == "time");
    CHECK(c.transfer.tof_max_days == 900.0);
  }
  SECTION("an unknown objective names the key and the value") {
    const ConfigError e = error_of(edit(kBodies, "stages = 40", "stages = 40\nobjective = \"fuel\""));
    CHECK(e.key == "transfer.objective");
    CHECK_THAT(e.what(), StartsWith("config error: transfer.objective = \"fuel\": "));
  }
  SECTION("tof_max_days: required with time, refused with mass, not below tof_days") {
    CHECK(message_of(edit(time, "tof_max_days = 900.0", "")) ==
          "config error: transfer.tof_max_days: missing (required with transfer.objective = \"time\")");
    const ConfigError m = error_of(edit(kBodies, "stages = 40", "stages = 40\ntof_max_days = 900.0"));
    CHECK(m.key == "transfer.tof_max_days");
    CHECK_THAT(m.what(), Contains("only with transfer.objective = \"time\""));
    const ConfigError lo = error_of(edit(time, "tof_max_days = 900.0", "tof_max_days = 300.0"));
    CHECK_THAT(lo.what(), StartsWith("config error: transfer.tof_max_days = 300.0: must be at least transfer.tof_days"));
    CHECK(error_of(edit(time, "tof_max_days = 900.0", "tof_max_days = \"long\"")).key == "transfer.tof_max_days");
  }
  SECTION("time needs bodies whose ephemeris covers the latest arrival") {
    const std::string stated =
        edit(kBase, "stages = 40", "stages = 40\nobjective = \"time\"\ntof_max_days = 900.0");
    const ConfigError e = error_of(stated);
    CHECK(e.key == "transfer.objective");
    CHECK_THAT(e.what(), Contains("given by body only"));
    const Epoch last = ephemeris_last_epoch("mars");
    const std::string far = std::to_string(static_cast<long long>(std::ceil(last.jd() - 2454201.0))) + ".0";
    const ConfigError r = error_of(edit(time, "tof_max_days = 900.0", "tof_max_days = " + far));
    CHECK(r.key == "transfer.tof_max_days");
    CHECK_THAT(r.what(), Contains("outside the ephemeris of 'mars'"));
  }
}
