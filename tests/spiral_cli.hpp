// Runs the spiral program (SPIRAL_BINARY) in a directory for the command-line
// tests: exit code, standard output and standard error.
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
  std::string out, err;
};

inline Run run_spiral(const std::string& args, const std::filesystem::path& dir) {
  const std::filesystem::path outf = dir / "stdout.txt", errf = dir / "stderr.txt";
  const std::string cmd = "cd '" + dir.string() + "' && '" + SPIRAL_BINARY + "' " + args + " >'" + outf.string() +
                          "' 2>'" + errf.string() + "'";
  const int st = std::system(cmd.c_str());
  Run r;
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  const auto slurp = [](const std::filesystem::path& f) {
    std::ifstream is(f);
    std::stringstream ss;
    ss << is.rdbuf();
    return ss.str();
  };
  r.out = slurp(outf);
  r.err = slurp(errf);
  return r;
}

}  // namespace spiral_test
