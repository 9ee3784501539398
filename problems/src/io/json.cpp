// The JSON layer of the solution files (io/json.hpp).
#include <spiral/io/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

namespace spiral::problems {

using nlohmann::json;

namespace solution_io {
nlohmann::json number_array(const Eigen::Ref<const Eigen::VectorXd>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

Eigen::Matrix<double, 6, 1> state6(const nlohmann::json& j, const char* key, const std::string& src) {
  const auto v = field<std::vector<double>>(j, key, src);
  if (v.size() != 6) throw SolutionError(src + ": field '" + std::string(key) + "' must have 6 entries");
  Eigen::Matrix<double, 6, 1> s;
  for (int i = 0; i < 6; ++i) {
    if (!std::isfinite(v[static_cast<std::size_t>(i)])) throw SolutionError(src + ": non-finite entry in '" + key + "'");
    s[i] = v[static_cast<std::size_t>(i)];
  }
  return s;
}
}  // namespace solution_io

json summary_to_json(const ddp::Summary& sum) {
  return {{"termination", ddp::to_string(sum.termination)},
          {"message", sum.message},
          {"iterations", sum.iterations},
          {"accepted_iterations", sum.accepted_iterations},
          {"objective", sum.objective},
          {"constraint_norm", sum.constraint_norm},
          {"total_seconds", sum.total_seconds},
          {"stm_seconds", sum.stm_seconds},
          {"backward_seconds", sum.backward_seconds},
          {"forward_seconds", sum.forward_seconds},
          {"penalty", sum.penalty},
          {"penalty_updates", sum.penalty_updates},
          {"sweep_threads", sum.sweep_threads}};
}

void write_json_file(const std::string& path, const json& j) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream os(tmp);
    if (!os) throw std::runtime_error("cannot write " + tmp);
    os << j.dump(2) << "\n";
    os.flush();
    if (!os) throw std::runtime_error("cannot write " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot rename " + tmp + " to " + path);
  }
}

json parse_json_text(std::string_view text, const std::string& source) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number beyond double (1e400)
    throw SolutionError(source + ": malformed JSON: " + e.what());
  }
}

json read_json_file(const std::string& path) {
  std::ifstream is(path, std::ios::binary);
  if (!is) throw SolutionError(path + ": cannot open");
  std::ostringstream text;
  text << is.rdbuf();
  if (is.bad()) throw SolutionError(path + ": cannot read");
  return parse_json_text(text.str(), path);
}

}  // namespace spiral::problems
