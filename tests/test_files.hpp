// Files of the source tree for the tests: shipped configs and test data, read as text,
// edited in place, and a config parse that must be refused.
#pragma once

#include <catch2/catch.hpp>

#include <spiral/io/config.hpp>

#include <fstream>
#include <sstream>
#include <string>

namespace spiral_test {

inline std::string read_text(const std::string& path) {
  std::ifstream is(path);
  std::stringstream ss;
  ss << is.rdbuf();
  return ss.str();
}
inline std::string config_path(const std::string& name) { return std::string(SPIRAL_SOURCE_DIR) + "/configs/" + name; }
inline std::string data(const std::string& name) { return std::string(SPIRAL_SOURCE_DIR) + "/tests/data/" + name; }

// s with the first `from` replaced by `to`; `from` must occur.
inline std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  REQUIRE(pos != std::string::npos);
  return s.replace(pos, from.size(), to);
}

// parse(text, source) must throw a ConfigError whose message contains `mention`.
template <class Parse>
void check_refused(const Parse& parse, const std::string& text, const std::string& mention) {
  INFO(mention);
  try {
    (void)parse(text, "test.toml");
    FAIL("accepted a bad config");
  } catch (const spiral::problems::ConfigError& e) {
    CHECK_THAT(std::string(e.what()), Catch::Contains(mention));
  }
}

}  // namespace spiral_test
