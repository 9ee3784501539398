// Config documents: one TOML file, or a file and the chain of files it extends, merged
// (config.hpp, ConfigDocument).
#include "spiral/io/config.hpp"

#include <filesystem>
#include <sstream>
#include <utility>

namespace spiral::problems {
namespace {

namespace fs = std::filesystem;

std::string quote_written(const toml::node& n) {
  if (n.is_table()) return "(table)";
  std::ostringstream os;
  os << toml::toml_formatter(n);
  return os.str();
}

std::string kind_of(const toml::table& root) {
  if (const auto* p = root.get_as<toml::table>("problem"))
    if (const auto* k = p->get_as<std::string>("kind")) return k->get();
  return {};
}

// Merges `over` into `base`, key by key: tables recursively, anything else replaces the
// base's value. Nodes are moved, so they keep their source (file, line) for messages.
void merge_into(toml::table& base, toml::table& over, const std::string& path, const std::string& base_name,
                const std::string& over_name) {
  for (auto&& [k, v] : over) {
    const std::string key(k.str());
    const std::string dotted = path.empty() ? key : path + "." + key;
    toml::node* b = base.get(key);
    if (b != nullptr && (b->is_table() != v.is_table())) {
      throw ConfigError(dotted, quote_written(v),
                        std::string(v.is_table() ? "is a table here but a value" : "is a value here but a table") +
                            " in " + base_name + ", which this file extends",
                        over_name, static_cast<int>(k.source().begin.line), static_cast<int>(k.source().begin.column));
    }
    if (b != nullptr && b->is_table()) {
      merge_into(*b->as_table(), *v.as_table(), dotted, base_name, over_name);
    } else {
      base.insert_or_assign(key, std::move(v));
    }
  }
}

struct Loader {
  ConfigDocument& doc;

  // Parses `text` (named `name`), resolves its `extends` and returns the merged table.
  // `seen`: canonical paths of the files of the chain so far, to refuse cycles.
  toml::table load(std::string_view text, const std::string& name, std::vector<std::string>& seen, int depth) {
    doc.texts[name] = std::string(text);
    doc.chain.push_back(name);
    // Parse the stored copy: the table's source regions refer to the name, and quoting
    // reads the lines of doc.texts.
    toml::table t = parse_toml(doc.texts[name], name);
    const toml::node* e = t.get("extends");
    if (e == nullptr) return t;
    const ConfigReader r(t, name, doc.texts[name]);
    const auto* s = e->as_string();
    if (s == nullptr) r.fail("extends", "expected a string (the path of the config this one extends)");
    if (s->get().empty()) r.fail("extends", "must not be empty");
    if (depth + 1 >= kMaxExtendsDepth)
      r.fail("extends", "too deep: at most " + std::to_string(kMaxExtendsDepth) + " files in an extends chain");
    fs::path base_path(s->get());
    if (base_path.is_relative()) base_path = fs::path(name).parent_path() / base_path;
    const std::string base_name = base_path.lexically_normal().string();
    std::error_code ec;
    const std::string canonical = fs::weakly_canonical(base_path, ec).string();
    for (const auto& c : seen)
      if (c == canonical) r.fail("extends", "a cycle: '" + base_name + "' is already in the chain");
    std::string base_text;
    // A base must be a regular file: a device or a pipe could be read forever.
    if (fs::exists(base_path, ec) && !fs::is_regular_file(base_path, ec))
      r.fail("extends", "cannot read '" + base_name + "': not a regular file");
    try {
      base_text = read_config_file(base_name);
    } catch (const ConfigError& err) {
      r.fail("extends", "cannot read '" + base_name + "': " + err.reason);
    }
    seen.push_back(canonical);
    toml::table base = load(base_text, base_name, seen, depth + 1);
    const std::string kb = kind_of(base), ko = kind_of(t);
    if (!kb.empty() && !ko.empty() && kb != ko) {
      const ConfigReader pr(*t.get_as<toml::table>("problem"), name, doc.texts[name]);
      throw ConfigError("problem.kind", pr.written("kind"),
                        "differs from kind = \"" + kb + "\" in " + base_name + ", which this file extends", name);
    }
    t.erase("extends");
    merge_into(base, t, "", base_name, name);
    return base;
  }
};

}  // namespace

ConfigDocument parse_config_document(std::string_view text, std::string source_name) {
  ConfigDocument doc;
  doc.source = std::move(source_name);
  std::error_code ec;
  std::vector<std::string> seen{fs::weakly_canonical(fs::path(doc.source), ec).string()};
  Loader loader{doc};
  doc.root = loader.load(text, doc.source, seen, 0);
  if (!doc.extends()) {
    doc.provenance_text = doc.texts[doc.source];
  } else {
    std::ostringstream os;
    os << "# " << doc.source;
    for (std::size_t i = 1; i < doc.chain.size(); ++i) os << " extends " << doc.chain[i];
    os << ": the merged document\n" << toml::toml_formatter(doc.root) << "\n";
    doc.provenance_text = os.str();
  }
  return doc;
}

ConfigDocument load_config_document(const std::string& path) {
  return parse_config_document(read_config_file(path), path);
}

std::string config_kind(const ConfigDocument& doc) {
  if (std::string k = kind_of(doc.root); !k.empty()) return k;
  return doc.root.contains("search") ? "search" : "";
}

}  // namespace spiral::problems
