// Runs the spiral program (SPIRAL_BINARY) in a directory for the command-line
// tests: exit code and standard error.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>

namespace spiral_test {

struct Run {
  int code = -1;
  std::string err;
};

inline Run run_spiral(const std::string& args, const std::filesystem::path& dir) {
  const std::filesystem::path errf = dir / "stderr.txt";
  const std::string cmd = "cd '" + dir.string() + "' && '" + SPIRAL_BINARY + "' " + args + " >/dev/null 2>'" +
                          errf.string() + "'";
  const int st = std::system(cmd.c_str());
  Run r;
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  std::ifstream is(errf);
  std::stringstream ss;
  ss << is.rdbuf();
  r.err = ss.str();
  return r;
}

}  // namespace spiral_test
