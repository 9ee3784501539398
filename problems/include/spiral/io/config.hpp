// TOML configuration files: a strict reader (every key typed, checked and accounted
// for), config documents with `extends`, and the readers the problem schemas share.
//
// Every error is a ConfigError whose message names the full dotted key and the value
// as written in the file, e.g.
//   config error: spacecraft.mass_kg = -5: must be positive
//   config error: spacecraft.thrust_n: missing (required)
//   config error: spacecraft.thrust: unknown key (did you mean 'thrust_n'?)
//   config error: transfer.stages = "forty": expected an integer
//   config error: earth_mars.toml:3:12: Error while parsing value: ...
// The command-line program maps ConfigError to exit status 2.
#pragma once

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

#include "spiral/ddp/options.hpp"
#include "spiral/astro/ephemeris.hpp"

namespace spiral::problems {

struct ConfigError : std::runtime_error {
  // Message: "config error: <key>[ = <value>]: <reason>"; with an empty key (errors of
  // the file as a whole) "config error: <source>[:<line>:<column>]: <reason>".
  ConfigError(std::string key, std::string value, std::string reason, std::string source = {},
              int line = 0, int column = 0);

  std::string key;     // full dotted key, e.g. "spacecraft.mass_kg"; "" for file errors
  std::string value;   // the value as written in the file; "" when absent
  std::string reason;  // e.g. "must be positive"
  std::string source;  // file (or source name) and 1-based position, when known
  int line = 0;
  int column = 0;
};

// A closed, open or half-open interval a number must lie in (after its type check).
struct Bounds {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;

  static Bounds any() { return {}; }
  static Bounds positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static Bounds non_negative() { return {0.0, std::numeric_limits<double>::infinity()}; }
  static Bounds at_least(double lo) { return {lo, std::numeric_limits<double>::infinity()}; }
  static Bounds closed(double lo, double hi) { return {lo, hi}; }
  [[nodiscard]] bool contains(double v) const;
  // "must be positive", "must be non-negative", "must be at least 1", "must be in [0, 1]".
  [[nodiscard]] std::string describe() const;
};

// A config file with its `extends` chain resolved (README, "Configs that extend
// others"). A file may start with
//   extends = "base.toml"      # relative to this file's directory
// and then says only what differs: its tables are merged into the base's key by key,
// recursively; a value (numbers, strings, arrays) replaces the base's. A base may extend
// another, up to kMaxExtendsDepth files. Refused, as ConfigError on `extends`: a value
// that is not a string, a file that cannot be read or parsed, a cycle, a deeper chain;
// and a key that is a table in one file and a value in the other, or a [problem] kind
// that differs from the base's. Unknown keys are refused by the schema as in one file,
// naming the file that set them.
struct ConfigDocument {
  std::string source;   // the file (or source name) given
  toml::table root;     // the merged document, without `extends`
  // Every file's text by its source name (the given one's included), for quoting values.
  std::map<std::string, std::string, std::less<>> texts;
  std::vector<std::string> chain;  // the given file first, then what it extends, and so on
  // The text kept with solutions for provenance: the file's own text, or for a chain the
  // merged document as one self-contained TOML file, headed by a comment naming the chain.
  std::string provenance_text;
  [[nodiscard]] bool extends() const { return chain.size() > 1; }
};
inline constexpr int kMaxExtendsDepth = 8;
// `source_name` names the text in messages; a relative `extends` is resolved against its
// directory.
ConfigDocument parse_config_document(std::string_view text, std::string source_name);
ConfigDocument load_config_document(const std::string& path);
// [problem] kind of a document; "search" for a document with a [search] table and no
// kind; "" otherwise (the schemas then say what is missing).
std::string config_kind(const ConfigDocument& doc);

// Reads one table of a parsed document and records which keys were asked for, so that
// reject_unknown() can refuse anything else (typos included). Readers of nested tables
// share the record with the reader they came from. Integers are accepted where numbers
// are expected, never the reverse; nan and inf are refused for every numeric key.
// Getters throw ConfigError; "_or" getters return the fallback when the key is absent.
class ConfigReader {
 public:
  static constexpr std::size_t any_length = static_cast<std::size_t>(-1);

  // `text` is the document's source text, used to quote values as written (without it,
  // values are re-formatted); it and `root` must outlive the reader and its children.
  ConfigReader(const toml::table& root, std::string source_name, std::string_view text = {});
  // The root of a document; `doc` must outlive the reader and its children.
  explicit ConfigReader(const ConfigDocument& doc);

  [[nodiscard]] const std::string& path() const { return path_; }  // "" at the root
  [[nodiscard]] std::string key_path(std::string_view key) const;  // "<path>.<key>"
  [[nodiscard]] const std::string& source_name() const;
  // The file that set `key` (differs from source_name() for a key a base file set);
  // source_name() when the key is absent.
  [[nodiscard]] std::string source_of(std::string_view key) const;
  [[nodiscard]] const toml::table& table_node() const { return *table_; }

  // Marks `key` as known and tells whether it is present.
  bool contains(std::string_view key) const;
  // Marks `key` as known; nullptr when absent.
  const toml::node* node(std::string_view key) const;

  double number(std::string_view key, Bounds b = {}) const;
  double number_or(std::string_view key, double fallback, Bounds b = {}) const;
  std::optional<double> optional_number(std::string_view key, Bounds b = {}) const;

  // 32-bit integers (the range of int is checked), and 64-bit ones.
  int integer(std::string_view key, Bounds b = {}) const;
  int integer_or(std::string_view key, int fallback, Bounds b = {}) const;
  std::int64_t integer64(std::string_view key, Bounds b = {}) const;
  std::int64_t integer64_or(std::string_view key, std::int64_t fallback, Bounds b = {}) const;

  std::string string(std::string_view key) const;
  std::string string_or(std::string_view key, std::string fallback) const;
  std::optional<std::string> optional_string(std::string_view key) const;
  // A string that must equal one of `choices` (exactly, case-sensitive).
  std::string one_of(std::string_view key, std::initializer_list<std::string_view> choices) const;
  std::string one_of_or(std::string_view key, std::string fallback,
                        std::initializer_list<std::string_view> choices) const;
  // The same over a table of names (a kind's registry, e.g. kCrtbpControlNames).
  std::string one_of_or(std::string_view key, std::string fallback, std::span<const std::string_view> choices) const;

  // An array of strings, each one of `choices`, none twice; empty when the key is absent.
  std::vector<std::string> choices_or_empty(std::string_view key,
                                            std::initializer_list<std::string_view> choices) const;
  bool boolean(std::string_view key) const;
  bool boolean_or(std::string_view key, bool fallback) const;

  // An array of numbers, of exactly `length` entries unless any_length; each in `b`.
  std::vector<double> numbers(std::string_view key, std::size_t length = any_length,
                              Bounds b = {}) const;
  std::optional<std::vector<double>> optional_numbers(std::string_view key,
                                                      std::size_t length = any_length,
                                                      Bounds b = {}) const;
  // A single number (returned as one entry) or an array of numbers; nullopt when absent.
  std::optional<std::vector<double>> optional_number_or_numbers(std::string_view key,
                                                                Bounds b = {}) const;

  // Nested tables (`[a.b]` or inline `b = { ... }`).
  ConfigReader table(std::string_view key) const;
  std::optional<ConfigReader> optional_table(std::string_view key) const;

  // The value of `key` as written in the file ("" when absent).
  std::string written(std::string_view key) const;
  // Throw a ConfigError on `key`, quoting its value as written.
  [[noreturn]] void fail(std::string_view key, std::string_view reason) const;
  // Throw "<key>: missing (<why>)", unless an unknown key close to `key` is present in
  // this table, in which case that one is reported with `key` as the suggestion.
  [[noreturn]] void fail_missing(std::string_view key, std::string_view why = "required") const;

  // Throws for the first key, at any depth below this table, that was never asked for
  // (or, for a key read as a table, not asked for inside it); suggests the closest
  // known key of the same table when it is close.
  void reject_unknown() const;

 private:
  struct State;
  ConfigReader(std::shared_ptr<State> state, const toml::table* table, std::string path);
  const toml::node* require(std::string_view key) const;
  [[noreturn]] void type_error(std::string_view key, std::string_view expected) const;
  double to_number(std::string_view key, const toml::node& n, Bounds b) const;
  std::int64_t to_integer(std::string_view key, const toml::node& n, Bounds b) const;
  std::vector<double> to_numbers(std::string_view key, const toml::node& n, std::size_t length,
                                 Bounds b) const;
  std::string to_string(std::string_view key, const toml::node& n) const;
  void check_choice(std::string_view key, const std::string& v, std::span<const std::string_view> choices) const;

  std::shared_ptr<State> state_;
  const toml::table* table_ = nullptr;
  std::string path_;
};

// The closest of `candidates` to `word` by edit distance (case-insensitive, transpositions
// counting one) or by prefix, when close enough to be a likely typo; "" otherwise.
std::string closest_key(std::string_view word, const std::vector<std::string>& candidates);

// Whole contents of a file; ConfigError (key "") when it cannot be read.
std::string read_config_file(const std::string& path);
// Parses TOML text; syntax errors become ConfigError with source, line and column.
toml::table parse_toml(std::string_view text, const std::string& source_name);

// Reads a [solver] table into ddp::Options (every field by the same name; `penalty` a
// number or an array of numbers), then Options::validate(), whose message becomes a
// ConfigError on "solver.<option>". `defaults` supplies the fields that are absent.
ddp::Options read_solver_options(const ConfigReader& solver, const ddp::Options& defaults = {});

// Upper bound of every schema's steps_per_stage (RK8 steps per stage;
// the thesis' cases use 1-2, and 1000 already makes a 40-stage solve take minutes).
inline constexpr int kMaxStepsPerStage = 1000;

// [transfer] max_steps_per_stage of a schema whose steps_per_stage is `steps_per_stage`:
// at most kMaxStepsPerStage, at least steps_per_stage (a ConfigError naming the key
// otherwise); absent, max(fallback, steps_per_stage). A converged solve that does not
// re-integrate is solved again with twice the RK8 steps per stage, up to it.
int read_max_steps_per_stage(const ConfigReader& transfer, int fallback, int steps_per_stage);

struct SpacecraftConfig {
  double mass_kg = 0.0;   // initial mass
  double thrust_n = 0.0;  // maximum thrust
  double isp_s = 0.0;     // specific impulse (g0 = 9.80665 m/s^2)
};

struct InitialGuessConfig {
  double throttle = 0.0;   // in [0, 1]
  double yaw_deg = 0.0;
  double pitch_deg = 0.0;
  // JSON solution to start from; "" when none. A relative path in the file is resolved
  // against the directory of the config's source name; the file must exist.
  std::string file;
  // Rendezvous only: complete revolutions the first iterate winds beyond the angle from
  // the departure to the target position (kinds/rendezvous/guess.hpp); it chooses the
  // controls itself, so throttle, yaw_deg, pitch_deg and file are then refused.
  std::optional<int> revolutions;
};

// [portfolio]: further solver settings for the same rendezvous, tried with the [solver]
// ones (entry 0) by `spiral solve`; see README, "Portfolio". Each entry is a table of
// [solver] keys that override [solver]:
//   [portfolio]
//   concurrent = 2                      # solves at once (default: min(entries, cores))
//   [portfolio.scaled]                  # any name; entries are tried in file order
//   control_scaling = [1.0, 0.1, 0.1]
// Without named entries the built-in ones apply (builtin_portfolio); enabled = false
// leaves [solver] alone.
struct PortfolioEntry {
  std::string name;
  ddp::Options options;
};
struct PortfolioConfig {
  bool enabled = true;
  int concurrent = 0;  // 0: min(number of entries, hardware threads)
  bool builtin = true; // entries are builtin_portfolio's
  std::vector<PortfolioEntry> entries;  // after [solver]; filled in by the reader
};
// The built-in alternatives to `solver`, in the order tried (io/config.cpp says why).
std::vector<PortfolioEntry> builtin_portfolio(const ddp::Options& solver);
// Largest `concurrent` accepted.
inline constexpr int kMaxPortfolioConcurrency = 64;
// [portfolio]: `enabled`, `concurrent` and named entries (tables of [solver] keys over
// `solver`), in the order they are written.
void read_portfolio(const ConfigReader& p, const ddp::Options& solver, PortfolioConfig& out);

// Readers shared by the problem schemas: [spacecraft]; [initial_guess] (relative
// `file` resolved against the directory of the file that set it); an epoch key (a string or a TOML
// local date/date-time) in time scale `scale`, returned as TDB, its text in `text`.
void read_spacecraft(const ConfigReader& s, SpacecraftConfig& sc);
void read_initial_guess(const ConfigReader& g, InitialGuessConfig& ig);
// The same keys without refusing others: for a schema whose [initial_guess] has more.
void read_guess_controls(const ConfigReader& g, InitialGuessConfig& ig);
// A path to an existing regular file ("" when the key is absent); relative to the
// directory of the file that set the key (ConfigReader::source_of).
std::string read_file_path(const ConfigReader& t, std::string_view key);
Epoch read_epoch(const ConfigReader& t, std::string_view key, const std::string& scale, std::string* text = nullptr);
// The same; nullopt when the key is absent.
std::optional<Epoch> optional_epoch(const ConfigReader& t, std::string_view key, const std::string& scale,
                                    std::string* text = nullptr);

}  // namespace spiral::problems
