// The JSON layer every kind's solution files share: typed fields with errors naming the
// file and the field, the solver summary, atomic writes, strict reads.
#pragma once

#include <spiral/ddp/options.hpp>
#include <spiral/ddp/solver.hpp>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>

namespace spiral::problems {

// Malformed or inconsistent solution file; the message names the file and field.
struct SolutionError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// The re-integration of a well-formed solution could not finish (a state the dynamics
// cannot take: a mass driven through zero, a zero radius): `spiral verify` reports the
// solution NOT FEASIBLE (exit 1), for every kind.
struct ReintegrationFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

namespace solution_io {
// A typed field of a solution file, or a SolutionError naming the file (`src`)
// and the field. Shared by the rendezvous and many-revolution readers.
// Integers are range-checked before narrowing: 4294967336 is not a 40-stage int.
template <class T>
T field(const nlohmann::json& j, const char* key, const std::string& src) {
  if (!j.contains(key)) throw SolutionError(src + ": missing field '" + key + "'");
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    const nlohmann::json& v = j.at(key);
    const bool in_range =
        (v.is_number_unsigned() && v.get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<T>::max())) ||
        (v.is_number_integer() && !v.is_number_unsigned() && v.get<std::int64_t>() >= std::numeric_limits<T>::min() &&
         v.get<std::int64_t>() <= std::numeric_limits<T>::max());
    if (!in_range)
      throw SolutionError(src + ": field '" + key + "' = " + v.dump() + ": expected an integer in [" +
                          std::to_string(std::numeric_limits<T>::min()) + ", " +
                          std::to_string(std::numeric_limits<T>::max()) + "]");
  }
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception& e) {
    throw SolutionError(src + ": field '" + key + "' has the wrong type (" + e.what() + ")");
  }
}

// A vector as a JSON array of numbers.
nlohmann::json number_array(const Eigen::Ref<const Eigen::VectorXd>& v);
// A field of six finite numbers (a state), or a SolutionError naming it.
Eigen::Matrix<double, 6, 1> state6(const nlohmann::json& j, const char* key, const std::string& src);
}  // namespace solution_io

// The solver summary as written into every solution file ("summary").
nlohmann::json summary_to_json(const ddp::Summary& summary);

// Writes atomically (temporary file, then rename): a failed run leaves no file.
void write_json_file(const std::string& path, const nlohmann::json& j);
// SolutionError (naming `path` or `source`) when the file cannot be read or is not JSON,
// including a number beyond the range of a double.
nlohmann::json read_json_file(const std::string& path);
nlohmann::json parse_json_text(std::string_view text, const std::string& source);

}  // namespace spiral::problems
