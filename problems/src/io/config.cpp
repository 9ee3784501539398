// TOML configuration: the strict ConfigReader and the readers the schemas share.
#include "spiral/io/config.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace spiral::problems {
namespace {

std::string num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

// A key as it would be written in a dotted path: bare when possible, quoted otherwise.
std::string quote_key(std::string_view k) {
  const bool bare = !k.empty() && std::all_of(k.begin(), k.end(), [](unsigned char c) {
    return std::isalnum(c) || c == '_' || c == '-';
  });
  if (bare) return std::string(k);
  std::string q = "\"";
  for (char c : k) {
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}

std::string join_path(const std::string& path, std::string_view key) {
  return path.empty() ? quote_key(key) : path + "." + quote_key(key);
}

std::string error_message(const std::string& key, const std::string& value,
                          const std::string& reason, const std::string& source, int line,
                          int column) {
  std::string head;
  if (!key.empty()) {
    head = key;
    if (!value.empty()) head += " = " + value;
  } else {
    head = source.empty() ? std::string("<config>") : source;
    if (line > 0) head += ":" + std::to_string(line) + ":" + std::to_string(column);
  }
  return "config error: " + head + ": " + reason;
}

// Optimal string alignment distance (Levenshtein with adjacent transpositions).
std::size_t edit_distance(const std::string& a, const std::string& b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= n; ++i)
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[n][m];
}

std::string clip(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r' || c == '\t') c = ' ';
  constexpr std::size_t kMax = 80;
  if (s.size() > kMax) s = s.substr(0, kMax - 3) + "...";
  return s;
}

// Byte offset of the 1-based codepoint column `col` in a UTF-8 line.
std::size_t byte_of_column(std::string_view line, std::size_t col) {
  std::size_t cp = 1, i = 0;
  while (i < line.size() && cp < col) {
    ++i;
    while (i < line.size() && (static_cast<unsigned char>(line[i]) & 0xC0) == 0x80) ++i;
    ++cp;
  }
  return i;
}

bool earlier(const toml::source_position& a, const toml::source_position& b) {
  return a.line != b.line ? a.line < b.line : a.column < b.column;
}

}  // namespace

// ---------------------------------------------------------------------------------------

ConfigError::ConfigError(std::string key_, std::string value_, std::string reason_,
                         std::string source_, int line_, int column_)
    : std::runtime_error(error_message(key_, value_, reason_, source_, line_, column_)),
      key(std::move(key_)),
      value(std::move(value_)),
      reason(std::move(reason_)),
      source(std::move(source_)),
      line(line_),
      column(column_) {}

bool Bounds::contains(double v) const {
  const bool above = lo_open ? v > lo : v >= lo;
  const bool below = hi_open ? v < hi : v <= hi;
  return above && below;
}

std::string Bounds::describe() const {
  const bool lo_inf = std::isinf(lo), hi_inf = std::isinf(hi);
  if (lo_inf && hi_inf) return "must be finite";
  if (hi_inf) {
    if (lo == 0.0) return lo_open ? "must be positive" : "must be non-negative";
    return (lo_open ? "must be greater than " : "must be at least ") + num(lo);
  }
  if (lo_inf) return (hi_open ? "must be less than " : "must be at most ") + num(hi);
  return std::string("must be in ") + (lo_open ? "(" : "[") + num(lo) + ", " + num(hi) +
         (hi_open ? ")" : "]");
}

std::string closest_key(std::string_view word, const std::vector<std::string>& candidates) {
  const std::string w = ascii_lower(word);
  std::string best;
  std::size_t best_d = std::string::npos;
  for (const std::string& cand : candidates) {
    const std::string c = ascii_lower(cand);
    const std::size_t d = edit_distance(w, c);
    const std::size_t longest = std::max(w.size(), c.size());
    const std::size_t shortest = std::min(w.size(), c.size());
    const std::size_t threshold = longest < 3 ? 0 : std::clamp<std::size_t>(longest / 3, 1, 3);
    const bool prefix = shortest >= 3 && (c.rfind(w, 0) == 0 || w.rfind(c, 0) == 0);
    const bool inside = shortest >= 4 && (c.find(w) != std::string::npos ||
                                          w.find(c) != std::string::npos);
    if ((d <= threshold || prefix || inside) && d < best_d) {
      best = cand;
      best_d = d;
    }
  }
  return best;
}

// ---------------------------------------------------------------------------------------

std::vector<std::string_view> split_lines(std::string_view text) {
  std::vector<std::string_view> lines;
  std::size_t start = 0;
  while (start <= text.size() && !text.empty()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    lines.push_back(line);
    if (end == text.size()) break;
    start = end + 1;
  }
  return lines;
}

struct ConfigReader::State {
  std::string source;
  // Lines of each file of the document, by source name (one file unless it extends others).
  std::map<std::string, std::vector<std::string_view>, std::less<>> lines_by_source;
  // Keys asked for, per table (including absent optional keys: they are the schema).
  std::map<const toml::table*, std::set<std::string, std::less<>>> known;
  std::map<const toml::table*, std::string> paths;

  // The file a node was written in (the document's own name when the parser gave none).
  [[nodiscard]] std::string_view file_of(const toml::source_region& src) const {
    return src.path ? std::string_view(*src.path) : std::string_view(source);
  }
  // " (set in base.toml)" for a node of a file this one extends; "" otherwise.
  [[nodiscard]] std::string origin_note(const toml::source_region& src) const {
    const std::string_view f = file_of(src);
    return f == source ? std::string() : " (set in " + std::string(f) + ")";
  }

  // The node's text as written in the document, or a re-formatting of it.
  [[nodiscard]] std::string quote(const toml::node& n) const {
    if (const auto* t = n.as_table(); t && !t->is_inline()) return "(table)";
    const auto& src = n.source();
    const auto it = lines_by_source.find(file_of(src));
    static const std::vector<std::string_view> kNone;
    const auto& lines = it == lines_by_source.end() ? kNone : it->second;
    if (!lines.empty() && src.begin.line > 0 && src.begin.line == src.end.line &&
        src.begin.line <= lines.size() && src.end.column > src.begin.column) {
      const std::string_view line = lines[src.begin.line - 1];
      const std::size_t b = byte_of_column(line, src.begin.column);
      const std::size_t e = byte_of_column(line, src.end.column);
      if (e > b) return clip(std::string(line.substr(b, e - b)));
    }
    if (const auto* s = n.as_string()) {  // e.g. a multi-line string: one line, escaped
      std::string q = "\"";
      for (char c : s->get()) {
        if (c == '\n') q += "\\n";
        else if (c == '"' || c == '\\') q += std::string("\\") + c;
        else q += c;
      }
      return clip(q + "\"");
    }
    std::ostringstream os;
    os << toml::toml_formatter(n);
    return clip(os.str());
  }
};

ConfigReader::ConfigReader(const toml::table& root, std::string source_name, std::string_view text)
    : state_(std::make_shared<State>()), table_(&root) {
  state_->source = std::move(source_name);
  state_->lines_by_source[state_->source] = split_lines(text);
  state_->known[table_];
  state_->paths[table_] = "";
}

ConfigReader::ConfigReader(const ConfigDocument& doc)
    : state_(std::make_shared<State>()), table_(&doc.root) {
  state_->source = doc.source;
  for (const auto& [name, text] : doc.texts) state_->lines_by_source[name] = split_lines(text);
  state_->known[table_];
  state_->paths[table_] = "";
}

ConfigReader::ConfigReader(std::shared_ptr<State> state, const toml::table* table, std::string path)
    : state_(std::move(state)), table_(table), path_(std::move(path)) {
  state_->known[table_];
  state_->paths[table_] = path_;
}

std::string ConfigReader::key_path(std::string_view key) const { return join_path(path_, key); }
const std::string& ConfigReader::source_name() const { return state_->source; }
std::string ConfigReader::source_of(std::string_view key) const {
  const toml::node* n = table_->get(key);
  return n ? std::string(state_->file_of(n->source())) : state_->source;
}

const toml::node* ConfigReader::node(std::string_view key) const {
  state_->known[table_].emplace(key);
  return table_->get(key);
}

bool ConfigReader::contains(std::string_view key) const { return node(key) != nullptr; }

std::string ConfigReader::written(std::string_view key) const {
  const toml::node* n = table_->get(key);
  return n ? state_->quote(*n) : std::string();
}

void ConfigReader::fail(std::string_view key, std::string_view reason) const {
  const toml::node* n = table_->get(key);
  int line = 0, column = 0;
  std::string why(reason), file = state_->source;
  if (n) {
    line = static_cast<int>(n->source().begin.line);
    column = static_cast<int>(n->source().begin.column);
    why += state_->origin_note(n->source());
    file = state_->file_of(n->source());
  }
  throw ConfigError(key_path(key), n ? state_->quote(*n) : std::string(), why, file, line, column);
}

void ConfigReader::fail_missing(std::string_view key, std::string_view why) const {
  // A present key that was never asked for and looks like `key` is most likely a typo of it.
  const auto& known = state_->known[table_];
  for (auto&& [k, v] : *table_) {
    if (known.count(k.str())) continue;
    if (!closest_key(k.str(), {std::string(key)}).empty()) {
      throw ConfigError(key_path(k.str()), "",
                        "unknown key (did you mean '" + std::string(key) + "'?)" + state_->origin_note(k.source()),
                        std::string(state_->file_of(k.source())),
                        static_cast<int>(k.source().begin.line),
                        static_cast<int>(k.source().begin.column));
    }
  }
  throw ConfigError(key_path(key), "", "missing (" + std::string(why) + ")", state_->source);
}

void ConfigReader::type_error(std::string_view key, std::string_view expected) const {
  fail(key, expected);
}

const toml::node* ConfigReader::require(std::string_view key) const {
  const toml::node* n = node(key);
  if (!n) fail_missing(key);
  return n;
}

double ConfigReader::to_number(std::string_view key, const toml::node& n, Bounds b) const {
  double v = 0.0;
  if (const auto* i = n.as_integer())
    v = static_cast<double>(i->get());
  else if (const auto* f = n.as_floating_point())
    v = f->get();
  else
    type_error(key, "expected a number");
  if (!std::isfinite(v)) fail(key, "must be finite");
  if (!b.contains(v)) fail(key, b.describe());
  return v;
}

std::int64_t ConfigReader::to_integer(std::string_view key, const toml::node& n, Bounds b) const {
  const auto* i = n.as_integer();
  if (!i) type_error(key, "expected an integer");
  const std::int64_t v = i->get();
  if (!b.contains(static_cast<double>(v))) fail(key, b.describe());
  return v;
}

std::vector<double> ConfigReader::to_numbers(std::string_view key, const toml::node& n,
                                             std::size_t length, Bounds b) const {
  const std::string expected =
      length == any_length ? std::string("expected an array of numbers")
                           : "expected an array of " + std::to_string(length) + " numbers";
  const auto* a = n.as_array();
  if (!a || (length != any_length && a->size() != length)) type_error(key, expected);
  std::vector<double> out;
  out.reserve(a->size());
  for (const toml::node& e : *a) {
    double v = 0.0;
    if (const auto* i = e.as_integer())
      v = static_cast<double>(i->get());
    else if (const auto* f = e.as_floating_point())
      v = f->get();
    else
      type_error(key, expected);
    if (!std::isfinite(v)) fail(key, "entries must be finite");
    if (!b.contains(v)) fail(key, "entries " + b.describe());
    out.push_back(v);
  }
  return out;
}

std::string ConfigReader::to_string(std::string_view key, const toml::node& n) const {
  const auto* s = n.as_string();
  if (!s) type_error(key, "expected a string");
  return s->get();
}

void ConfigReader::check_choice(std::string_view key, const std::string& v,
                                std::span<const std::string_view> choices) const {
  if (std::find(choices.begin(), choices.end(), v) != choices.end()) return;
  std::string list;
  for (auto c : choices) list += (list.empty() ? "" : ", ") + std::string(c);
  fail(key, "must be one of " + list);
}

double ConfigReader::number(std::string_view key, Bounds b) const {
  return to_number(key, *require(key), b);
}
double ConfigReader::number_or(std::string_view key, double fallback, Bounds b) const {
  const toml::node* n = node(key);
  return n ? to_number(key, *n, b) : fallback;
}
std::optional<double> ConfigReader::optional_number(std::string_view key, Bounds b) const {
  const toml::node* n = node(key);
  if (!n) return std::nullopt;
  return to_number(key, *n, b);
}

namespace {
constexpr double kIntMin = static_cast<double>(INT_MIN), kIntMax = static_cast<double>(INT_MAX);
}

int ConfigReader::integer(std::string_view key, Bounds b) const {
  const std::int64_t v = integer64(key, b);
  if (v < INT_MIN || v > INT_MAX) fail(key, Bounds::closed(kIntMin, kIntMax).describe());
  return static_cast<int>(v);
}
int ConfigReader::integer_or(std::string_view key, int fallback, Bounds b) const {
  const toml::node* n = node(key);
  if (!n) return fallback;
  return integer(key, b);
}
std::int64_t ConfigReader::integer64(std::string_view key, Bounds b) const {
  return to_integer(key, *require(key), b);
}
std::int64_t ConfigReader::integer64_or(std::string_view key, std::int64_t fallback,
                                        Bounds b) const {
  const toml::node* n = node(key);
  return n ? to_integer(key, *n, b) : fallback;
}

std::string ConfigReader::string(std::string_view key) const { return to_string(key, *require(key)); }
std::string ConfigReader::string_or(std::string_view key, std::string fallback) const {
  const toml::node* n = node(key);
  return n ? to_string(key, *n) : fallback;
}
std::optional<std::string> ConfigReader::optional_string(std::string_view key) const {
  const toml::node* n = node(key);
  if (!n) return std::nullopt;
  return to_string(key, *n);
}
std::string ConfigReader::one_of(std::string_view key,
                                 std::initializer_list<std::string_view> choices) const {
  std::string v = string(key);
  check_choice(key, v, std::span<const std::string_view>(choices.begin(), choices.size()));
  return v;
}
std::string ConfigReader::one_of_or(std::string_view key, std::string fallback,
                                    std::initializer_list<std::string_view> choices) const {
  return one_of_or(key, std::move(fallback), std::span<const std::string_view>(choices.begin(), choices.size()));
}
std::string ConfigReader::one_of_or(std::string_view key, std::string fallback,
                                    std::span<const std::string_view> choices) const {
  const toml::node* n = node(key);
  if (!n) return fallback;
  std::string v = to_string(key, *n);
  check_choice(key, v, choices);
  return v;
}

std::vector<std::string> ConfigReader::choices_or_empty(std::string_view key,
                                                        std::initializer_list<std::string_view> choices) const {
  const toml::node* n = node(key);
  if (!n) return {};
  const auto* a = n->as_array();
  if (!a) type_error(key, "expected an array of strings");
  std::vector<std::string> out;
  for (const toml::node& e : *a) {
    const auto* s = e.as_string();
    if (!s) type_error(key, "expected an array of strings");
    std::string v = s->get();
    check_choice(key, v, std::span<const std::string_view>(choices.begin(), choices.size()));
    if (std::find(out.begin(), out.end(), v) != out.end()) fail(key, "lists \"" + v + "\" twice");
    out.push_back(std::move(v));
  }
  return out;
}

bool ConfigReader::boolean(std::string_view key) const {
  const auto* b = require(key)->as_boolean();
  if (!b) type_error(key, "expected a boolean (true or false)");
  return b->get();
}
bool ConfigReader::boolean_or(std::string_view key, bool fallback) const {
  if (!node(key)) return fallback;
  return boolean(key);
}

std::vector<double> ConfigReader::numbers(std::string_view key, std::size_t length,
                                          Bounds b) const {
  return to_numbers(key, *require(key), length, b);
}
std::optional<std::vector<double>> ConfigReader::optional_numbers(std::string_view key,
                                                                  std::size_t length,
                                                                  Bounds b) const {
  const toml::node* n = node(key);
  if (!n) return std::nullopt;
  return to_numbers(key, *n, length, b);
}
std::optional<std::vector<double>> ConfigReader::optional_number_or_numbers(std::string_view key,
                                                                            Bounds b) const {
  const toml::node* n = node(key);
  if (!n) return std::nullopt;
  if (n->is_number()) return std::vector<double>{to_number(key, *n, b)};
  if (!n->is_array()) type_error(key, "expected a number or an array of numbers");
  return to_numbers(key, *n, any_length, b);
}

ConfigReader ConfigReader::table(std::string_view key) const {
  const toml::node* n = require(key);
  const auto* t = n->as_table();
  if (!t) type_error(key, "expected a table");
  return ConfigReader(state_, t, key_path(key));
}
std::optional<ConfigReader> ConfigReader::optional_table(std::string_view key) const {
  if (!node(key)) return std::nullopt;
  return table(key);
}

void ConfigReader::reject_unknown() const {
  struct Unknown {
    const toml::table* table;
    std::string path;
    std::string key;
    toml::source_position pos;
    toml::source_region source;
  };
  std::optional<Unknown> first;
  // Depth-first over this subtree; report the unknown key that comes first in the file.
  auto visit = [&](auto&& self, const toml::table& t, const std::string& path) -> void {
    const auto it = state_->known.find(&t);
    for (auto&& [k, v] : t) {
      const bool known = it != state_->known.end() && it->second.count(k.str()) > 0;
      if (!known) {
        if (!first || earlier(k.source().begin, first->pos))
          first = Unknown{&t, path, std::string(k.str()), k.source().begin, k.source()};
        continue;
      }
      if (const auto* sub = v.as_table()) self(self, *sub, join_path(path, k.str()));
    }
  };
  visit(visit, *table_, path_);
  if (!first) return;

  std::string suggestion;
  if (const auto it = state_->known.find(first->table); it != state_->known.end())
    suggestion = closest_key(first->key,
                             std::vector<std::string>(it->second.begin(), it->second.end()));
  if (suggestion.empty()) {
    // Perhaps a key of another table (e.g. written above its table header).
    const std::string k = ascii_lower(first->key);
    for (const auto& [t, keys] : state_->known) {
      if (t == first->table) continue;
      for (const auto& known : keys)
        if (ascii_lower(known) == k) {
          suggestion = join_path(state_->paths[t], known);
          break;
        }
      if (!suggestion.empty()) break;
    }
  }
  throw ConfigError(join_path(first->path, first->key), "",
                    (suggestion.empty() ? "unknown key"
                                        : "unknown key (did you mean '" + suggestion + "'?)") +
                        state_->origin_note(first->source),
                    std::string(state_->file_of(first->source)), static_cast<int>(first->pos.line),
                    static_cast<int>(first->pos.column));
}

// ---------------------------------------------------------------------------------------

std::string read_config_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw ConfigError("", "", "cannot read: is a directory", path);
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw ConfigError("", "", std::string("cannot open file (") + std::strerror(err) + ")", path);
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw ConfigError("", "", "cannot read file", path);
  return ss.str();
}

toml::table parse_toml(std::string_view text, const std::string& source_name) {
  try {
    return toml::parse(text, std::string_view(source_name));
  } catch (const toml::parse_error& e) {
    throw ConfigError("", "", std::string(e.description()), source_name,
                      static_cast<int>(e.source().begin.line),
                      static_cast<int>(e.source().begin.column));
  }
}

int read_max_steps_per_stage(const ConfigReader& t, int fallback, int steps_per_stage) {
  const int m = t.integer_or("max_steps_per_stage", std::max(fallback, steps_per_stage),
                             Bounds::closed(1, kMaxStepsPerStage));
  if (m < steps_per_stage)
    t.fail("max_steps_per_stage", "must be at least transfer.steps_per_stage (" + std::to_string(steps_per_stage) + ")");
  return m;
}

ddp::Options read_solver_options(const ConfigReader& s, const ddp::Options& defaults) {
  ddp::Options o = defaults;
  o.max_iterations = s.integer_or("max_iterations", o.max_iterations);
  o.time_limit_s = s.number_or("time_limit_s", o.time_limit_s);
  o.feasibility_tolerance = s.number_or("feasibility_tolerance", o.feasibility_tolerance);
  o.optimality_tolerance = s.number_or("optimality_tolerance", o.optimality_tolerance);
  o.trust_region_initial = s.number_or("trust_region_initial", o.trust_region_initial);
  o.trust_region_min = s.number_or("trust_region_min", o.trust_region_min);
  o.trust_region_max = s.number_or("trust_region_max", o.trust_region_max);
  o.trust_region_kappa = s.number_or("trust_region_kappa", o.trust_region_kappa);
  o.trust_region_epsilon = s.number_or("trust_region_epsilon", o.trust_region_epsilon);
  if (auto p = s.optional_number_or_numbers("penalty")) o.penalty = std::move(*p);
  if (auto c = s.optional_number_or_numbers("control_scaling")) o.control_scaling = std::move(*c);
  o.penalty_growth = s.number_or("penalty_growth", o.penalty_growth);
  o.penalty_max = s.number_or("penalty_max", o.penalty_max);
  o.warm_start_penalty = s.number_or("warm_start_penalty", o.warm_start_penalty);
  o.penalty_decrease = s.number_or("penalty_decrease", o.penalty_decrease);
  o.penalty_check_iterations = s.integer_or("penalty_check_iterations", o.penalty_check_iterations);
  o.infeasibility_checks = s.integer_or("infeasibility_checks", o.infeasibility_checks);
  o.threads = s.integer_or("threads", o.threads);
  o.parallel_work_per_thread_s = s.number_or("parallel_work_per_thread_s", o.parallel_work_per_thread_s);
  o.update_multipliers = s.boolean_or("update_multipliers", o.update_multipliers);
  o.max_stall_iterations = s.integer_or("max_stall_iterations", o.max_stall_iterations);
  o.max_feedback_gain = s.number_or("max_feedback_gain", o.max_feedback_gain);
  o.bound_convex_gains = s.boolean_or("bound_convex_gains", o.bound_convex_gains);
  o.multiplier_step_cap = s.number_or("multiplier_step_cap", o.multiplier_step_cap);
  o.model_error_floor = s.number_or("model_error_floor", o.model_error_floor);
  o.max_constraint_growth = s.number_or("max_constraint_growth", o.max_constraint_growth);
  s.reject_unknown();

  // Semantic checks live in Options::validate(), whose messages read
  // "<option> = <value>: <reason>"; re-attach them to the key and its text in the file.
  const std::string msg = o.validate();
  if (msg.empty()) return o;
  const std::size_t eq = msg.find(" = ");
  const std::size_t colon = eq == std::string::npos ? std::string::npos : msg.find(": ", eq + 3);
  if (colon == std::string::npos) throw ConfigError(s.path(), "", msg, s.source_name());
  const std::string name = msg.substr(0, eq);
  const std::string value = msg.substr(eq + 3, colon - eq - 3);
  const std::string reason = msg.substr(colon + 2);
  if (s.contains(name)) s.fail(name, reason);
  throw ConfigError(s.key_path(name), value + " (default)", reason, s.source_name());
}

std::vector<PortfolioEntry> builtin_portfolio(const ddp::Options& solver) {
  // Alternatives to the [solver] settings for a rendezvous, in the order tried (README,
  // "Portfolio"). Chosen from the robustness benchmark's grid, where no single setting
  // solved every feasible case; each entry below won a case the library's settings
  // lost (tools/bench/robustness.sh, CHANGELOG.md):
  //  - the steering angles' trust region widened tenfold against the throttle's
  //    (D = diag(1, 0.1, 0.1), eq. 3.38; the thesis scales the angles by 1/pi, eq. 7.7):
  //    EMB -> Mars 2025-05-18, EMB -> Venus 2035-03-14, Earth-Mars at 400 stages with
  //    the shipped [solver];
  //  - a constant penalty 100 (penalty_growth = 1): EMB -> Venus 2022-11-11;
  //  - penalty 1 with a small first radius (0.01): TOPS P0 from its winding guess.
  // Ordered by the cases each won (3, 1, 1).
  std::vector<PortfolioEntry> out;
  ddp::Options a = solver;
  a.control_scaling = {1.0, 0.1, 0.1};
  out.push_back({"scaled_angles", a});
  ddp::Options b = solver;
  b.penalty = {100.0};
  b.penalty_growth = 1.0;
  out.push_back({"penalty_100", b});
  ddp::Options c = solver;
  c.penalty = {1.0};
  c.trust_region_initial = 0.01;
  out.push_back({"cautious", c});
  return out;
}

// ---------------------------------------------------------------------------------------
// Readers shared by the schemas.
namespace {

// "YYYY-MM-DD[Thh:mm:ss[.fffffffff]]" of a TOML local date or date-time.
std::string iso_text(const toml::date& d, const toml::time* t) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02d", int(d.year), int(d.month), int(d.day));
  std::string s = buf;
  if (t) {
    std::snprintf(buf, sizeof buf, "T%02d:%02d:%02d", int(t->hour), int(t->minute),
                  int(t->second));
    s += buf;
    if (t->nanosecond != 0) {
      std::snprintf(buf, sizeof buf, ".%09u", unsigned(t->nanosecond));
      std::string frac = buf;
      while (frac.back() == '0') frac.pop_back();
      s += frac;
    }
  }
  return s;
}

}  // namespace

void read_spacecraft(const ConfigReader& s, SpacecraftConfig& sc) {
  sc.mass_kg = s.number("mass_kg", Bounds::positive());
  sc.thrust_n = s.number("thrust_n", Bounds::positive());
  sc.isp_s = s.number("isp_s", Bounds::positive());
  s.reject_unknown();
}

Epoch read_epoch(const ConfigReader& t, std::string_view key, const std::string& scale, std::string* text) {
  if (auto e = optional_epoch(t, key, scale, text)) return *e;
  t.fail_missing(key);
}

std::optional<Epoch> optional_epoch(const ConfigReader& t, std::string_view key, const std::string& scale,
                                    std::string* text) {
  // The epoch is a string; a TOML local date or date-time (unquoted) is taken as its text.
  const toml::node* e = t.node(key);
  if (!e) return std::nullopt;
  std::string written;
  if (const auto* s = e->as_string()) {
    written = s->get();
  } else if (const auto* d = e->as_date()) {
    written = iso_text(d->get(), nullptr);
  } else if (const auto* dt = e->as_date_time()) {
    if (dt->get().offset)
      t.fail(key, "time-zone offsets are not supported: give the epoch as a string and set the time scale");
    written = iso_text(dt->get().date, &dt->get().time);
  } else {
    t.fail(key, "expected a string");
  }
  if (text) *text = written;
  try {
    return parse_epoch(written, scale);
  } catch (const EphemerisError& err) {
    std::string why = err.what();
    if (why.rfind("parse_epoch: ", 0) == 0) why = why.substr(13);
    t.fail(key, why);
  }
}

// [portfolio]: `enabled`, `concurrent` and named entries (tables of [solver] keys over
// `solver`), in the order they are written.
void read_portfolio(const ConfigReader& p, const ddp::Options& solver, PortfolioConfig& out) {
  out.enabled = p.boolean_or("enabled", true);
  if (p.contains("concurrent")) out.concurrent = p.integer("concurrent", Bounds::closed(1, kMaxPortfolioConcurrency));
  std::vector<std::pair<toml::source_position, std::string>> names;
  for (auto&& [k, v] : p.table_node())
    if (v.is_table()) names.emplace_back(k.source().begin, std::string(k.str()));
  std::sort(names.begin(), names.end(), [](const auto& a, const auto& b) {
    return a.first.line != b.first.line ? a.first.line < b.first.line : a.first.column < b.first.column;
  });
  if (!names.empty()) {
    out.builtin = false;
    out.entries.clear();
    for (const auto& [pos, name] : names) out.entries.push_back({name, read_solver_options(p.table(name), solver)});
  }
  if (!out.enabled) {
    if (!names.empty()) p.fail("enabled", "is false, yet entries are given (" + names.front().second + ", ...)");
    out.entries.clear();
  }
  p.reject_unknown();
}

void read_guess_controls(const ConfigReader& g, InitialGuessConfig& ig) {
  ig.throttle = g.number_or("throttle", ig.throttle, Bounds::closed(0.0, 1.0));
  ig.yaw_deg = g.number_or("yaw_deg", ig.yaw_deg);
  ig.pitch_deg = g.number_or("pitch_deg", ig.pitch_deg);
  ig.file = read_file_path(g, "file");
}

void read_initial_guess(const ConfigReader& g, InitialGuessConfig& ig) {
  read_guess_controls(g, ig);
  g.reject_unknown();
}

std::string read_file_path(const ConfigReader& t, std::string_view key) {
  const auto f = t.optional_string(key);
  if (!f) return {};
  if (f->empty()) t.fail(key, "must not be empty");
  std::filesystem::path p(*f);
  // Relative to the file that set it: a base file's own directory for a key it set.
  if (p.is_relative()) p = std::filesystem::path(t.source_of(key)).parent_path() / p;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(p, ec)) t.fail(key, "no such file (looked for '" + p.string() + "')");
  return p.string();
}

}  // namespace spiral::problems
