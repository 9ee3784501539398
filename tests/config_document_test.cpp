// Config documents: `extends` chains merged key by key, with the strict reader's
// messages naming the file that set a key, and every way a chain can be wrong refused.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>

#include "spiral/kinds/rendezvous/config.hpp"
#include "spiral/kinds/manyrev/manyrev.hpp"

using namespace spiral::problems;
using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;
namespace fs = std::filesystem;

namespace {

// The shipped ERFA Earth-Mars config (no arrays, [solver] penalty 10, 40 stages).
const std::string kBase = read_config_file(std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007_erfa.toml");

// A directory of config files, removed at the end of the test.
struct Dir {
  fs::path path;
  explicit Dir(const std::string& name) : path(fs::temp_directory_path() / ("spiral_config_document_" + name)) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~Dir() { fs::remove_all(path); }
  std::string write(const std::string& file, const std::string& text) const {
    const fs::path p = path / file;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
    return p.string();
  }
};

std::string load_error(const std::string& path) {
  try {
    load_rendezvous_config(path);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST_CASE("extends: a file says only what differs from its base", "[config][extends]") {
  const Dir d("merge");
  d.write("base.toml", kBase);
  d.write("mid.toml", "extends = \"base.toml\"\n[solver]\ncontrol_scaling = [1.0, 0.1, 0.1]\n");
  const std::string child = d.write("child.toml", R"(extends = "mid.toml"
[problem]
name = "child"
[transfer]
stages = 20              # replaces 40; the other [transfer] keys stay the base's
[solver]
control_scaling = [1.0, 0.5, 0.5]   # an array replaces the base's as a whole
threads = 1                         # a key no base has
)");
  const RendezvousConfig c = load_rendezvous_config(child);
  CHECK(c.name == "child");
  CHECK(c.transfer.stages == 20);
  CHECK(c.transfer.tof_days == 348.79);
  CHECK(c.arrival.body == "mars");
  CHECK(c.solver.penalty == std::vector<double>{10.0});
  CHECK(c.solver.max_iterations == 1000);
  CHECK(c.solver.control_scaling == std::vector<double>{1.0, 0.5, 0.5});
  CHECK(c.solver.threads == 1);
  CHECK(load_rendezvous_config((d.path / "mid.toml").string()).solver.control_scaling ==
        std::vector<double>{1.0, 0.1, 0.1});

  const ConfigDocument doc = load_config_document(child);
  REQUIRE(doc.chain.size() == 3);
  CHECK(doc.chain[0] == child);
  CHECK(fs::equivalent(doc.chain[1], d.path / "mid.toml"));
  CHECK(fs::equivalent(doc.chain[2], d.path / "base.toml"));
  CHECK(config_kind(doc) == "rendezvous");

  // The provenance text is one self-contained document: it parses to the same config.
  CHECK_THAT(c.text, StartsWith("# " + child + " extends "));
  const RendezvousConfig again = parse_rendezvous_config(c.text, "again.toml");
  CHECK(again.name == "child");
  CHECK(again.transfer.stages == 20);
  CHECK(again.transfer.departure.jd() == c.transfer.departure.jd());
  CHECK(again.solver.control_scaling == c.solver.control_scaling);
  CHECK(again.solver.threads == 1);
  CHECK_FALSE(load_config_document(d.path.string() + "/base.toml").extends());
  // Without extends the text is the file's own, byte for byte.
  CHECK(load_rendezvous_config((d.path / "base.toml").string()).text == kBase);
}

TEST_CASE("extends: chains, and paths relative to the file that names them", "[config][extends]") {
  const Dir d("chain");
  d.write("common/base.toml", kBase);
  d.write("common/mid.toml", "extends = \"base.toml\"\n[transfer]\nstages = 30\ntof_days = 300\n");
  const std::string top = d.write("cases/top.toml", "extends = \"../common/mid.toml\"\n[transfer]\nstages = 10\n");
  const RendezvousConfig c = load_rendezvous_config(top);
  CHECK(c.transfer.stages == 10);
  CHECK(c.transfer.tof_days == 300.0);
  CHECK(c.spacecraft.mass_kg == 1000.0);
  CHECK(load_config_document(top).chain.size() == 3);

  // initial_guess.file set in a base is found next to that base.
  d.write("common/guess.json", "{}\n");
  d.write("common/with_guess.toml", "extends = \"base.toml\"\n[initial_guess]\nfile = \"guess.json\"\n");
  const std::string user = d.write("cases/user.toml", "extends = \"../common/with_guess.toml\"\n");
  CHECK(fs::equivalent(load_rendezvous_config(user).initial_guess.file, d.path / "common" / "guess.json"));
}

TEST_CASE("extends: what is refused, naming the key, the value and the file", "[config][extends]") {
  const Dir d("errors");
  const std::string base = d.write("base.toml", kBase);

  SECTION("a key the schema does not know, in the base, names the base") {
    d.write("typo_base.toml", kBase + "\n[departure_typo]\nx = 1\n");
    const std::string c = d.write("c.toml", "extends = \"typo_base.toml\"\n");
    CHECK_THAT(load_error(c), StartsWith("config error: departure_typo: unknown key"));
    CHECK_THAT(load_error(c), Contains("(set in " + (d.path / "typo_base.toml").string() + ")"));
  }
  SECTION("a bad value in the extending file is quoted as written there") {
    const std::string c = d.write("c.toml", "extends = \"base.toml\"\n[spacecraft]\nmass_kg = -5\n");
    CHECK(load_error(c) == "config error: spacecraft.mass_kg = -5: must be positive");
  }
  SECTION("a bad value in the base says where it was set") {
    std::string bad = kBase;
    bad.replace(bad.find("thrust_n = 0.5"), 14, "thrust_n = -0.5");
    d.write("bad_base.toml", bad);
    const std::string c = d.write("c.toml", "extends = \"bad_base.toml\"\n");
    CHECK(load_error(c) == "config error: spacecraft.thrust_n = -0.5: must be positive (set in " +
                               (d.path / "bad_base.toml").string() + ")");
  }
  SECTION("extends must be a string") {
    const std::string c = d.write("c.toml", "extends = 3\n");
    CHECK_THAT(load_error(c), StartsWith("config error: extends = 3: expected a string"));
  }
  SECTION("extends must not be empty") {
    const std::string c = d.write("c.toml", "extends = \"\"\n");
    CHECK(load_error(c) == "config error: extends = \"\": must not be empty");
  }
  SECTION("a base that does not exist") {
    const std::string c = d.write("c.toml", "extends = \"nope.toml\"\n");
    CHECK_THAT(load_error(c), StartsWith("config error: extends = \"nope.toml\": cannot read '" +
                                         (d.path / "nope.toml").string() + "'"));
    CHECK_THAT(load_error(c), Contains("No such file"));
  }
  SECTION("a base that is not a regular file") {
    const std::string c = d.write("c.toml", "extends = \"/dev/zero\"\n");
    CHECK_THAT(load_error(c), StartsWith("config error: extends = \"/dev/zero\": cannot read '/dev/zero': not a regular file"));
  }
  SECTION("a syntax error in the base names the base, line and column") {
    d.write("broken.toml", "[problem]\nkind = \"rendezvous\n");
    const std::string c = d.write("c.toml", "extends = \"broken.toml\"\n");
    CHECK_THAT(load_error(c), StartsWith("config error: " + (d.path / "broken.toml").string() + ":2:"));
  }
  SECTION("a cycle") {
    d.write("a.toml", "extends = \"b.toml\"\n");
    const std::string b = d.write("b.toml", "extends = \"a.toml\"\n");
    CHECK_THAT(load_error(b), Contains("a cycle"));
    const std::string self = d.write("self.toml", "extends = \"./self.toml\"\n");
    CHECK_THAT(load_error(self), StartsWith("config error: extends = \"./self.toml\": a cycle"));
  }
  SECTION("a chain deeper than kMaxExtendsDepth") {
    d.write("f0.toml", kBase);
    for (int i = 1; i <= kMaxExtendsDepth; ++i)
      d.write("f" + std::to_string(i) + ".toml", "extends = \"f" + std::to_string(i - 1) + ".toml\"\n");
    // kMaxExtendsDepth files in all: accepted; one more: refused.
    CHECK_NOTHROW(load_rendezvous_config((d.path / ("f" + std::to_string(kMaxExtendsDepth - 1) + ".toml")).string()));
    CHECK_THAT(load_error((d.path / ("f" + std::to_string(kMaxExtendsDepth) + ".toml")).string()), Contains("too deep"));
  }
  SECTION("a table in one file and a value in the other") {
    const std::string c = d.write("c.toml", "extends = \"base.toml\"\nsolver = 3\n");
    CHECK_THAT(load_error(c), StartsWith("config error: solver = 3: is a value here but a table in "));
    const std::string c2 = d.write("c2.toml", "extends = \"base.toml\"\n[transfer.stages]\nx = 1\n");
    CHECK_THAT(load_error(c2), StartsWith("config error: transfer.stages = (table): is a table here but a value in "));
  }
  SECTION("a different problem kind") {
    const std::string c = d.write("c.toml", "extends = \"base.toml\"\n[problem]\nkind = \"manyrev\"\n");
    CHECK_THAT(load_error(c), StartsWith("config error: problem.kind = \"manyrev\": differs from kind = \"rendezvous\" in "));
  }
  SECTION("extends below the root is an unknown key") {
    const std::string c = d.write("c.toml", kBase + "\n[portfolio]\nextends = \"base.toml\"\n");
    CHECK_THAT(load_error(c), StartsWith("config error: portfolio.extends: unknown key"));
  }
}

TEST_CASE("extends: the shipped GTO-GEO family parses to the settings its comments state", "[config][extends]") {
  const std::string dir = std::string(SPIRAL_SOURCE_DIR) + "/configs/";
  const ManyRevConfig two = load_manyrev_config(dir + "gto_geo_mee24_two_body.toml");
  const ManyRevConfig j2 = load_manyrev_config(dir + "gto_geo_mee24_j2.toml");
  const ManyRevConfig moon = load_manyrev_config(dir + "gto_geo_mee24_j2_moon.toml");
  CHECK_FALSE(two.spec.j2);
  CHECK(j2.spec.j2);
  CHECK_FALSE(j2.spec.moon);
  CHECK(moon.spec.j2);
  CHECK(moon.spec.moon);
  for (const ManyRevConfig* c : {&j2, &moon}) {
    CHECK(c->spec.revolutions == two.spec.revolutions);
    CHECK(c->spec.stages_per_revolution == two.spec.stages_per_revolution);
    CHECK(c->solver.penalty == two.solver.penalty);
    CHECK(c->energy_to_fuel == two.energy_to_fuel);
  }
}
