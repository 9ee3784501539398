#include "spiral/archive/archive.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <fstream>
#include <limits>
#include <random>
#include <unordered_map>
#include <variant>

#include <fcntl.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <unistd.h>

namespace spiral::archive {

ArchiveError::ArchiveError(Kind kind, const std::string& message, int sqlite_code)
    : std::runtime_error(message), kind_(kind), sqlite_code_(sqlite_code) {}

std::string_view to_string(RunStatus status) {
  switch (status) {
    case RunStatus::running: return "running";
    case RunStatus::finished: return "finished";
    case RunStatus::interrupted: return "interrupted";
    case RunStatus::failed: return "failed";
  }
  return "failed";
}

RunStatus parse_run_status(std::string_view text) {
  for (auto s : {RunStatus::running, RunStatus::finished, RunStatus::interrupted, RunStatus::failed})
    if (to_string(s) == text) return s;
  throw ArchiveError(ArchiveError::Kind::database, fmt::format("unknown run status '{}'", text));
}

namespace {

using Kind = ArchiveError::Kind;

Kind kind_of(int rc) {
  switch (rc & 0xff) {
    case SQLITE_FULL: return Kind::disk_full;
    case SQLITE_BUSY:
    case SQLITE_LOCKED: return Kind::busy;
    case SQLITE_READONLY: return Kind::read_only;
    case SQLITE_CONSTRAINT: return Kind::invalid_record;
    case SQLITE_NOTADB: return Kind::not_an_archive;
    default: return Kind::database;
  }
}

[[noreturn]] void throw_sqlite(sqlite3* db, int rc, std::string_view context) {
  // The connection's message is more specific than the code's generic text
  // (it names the failed constraint, for instance).
  const char* msg = db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  const int code = db ? sqlite3_extended_errcode(db) : rc;
  throw ArchiveError(kind_of(rc), fmt::format("{}: {} (SQLite code {})", context, msg, code), code);
}

struct DbClose {
  void operator()(sqlite3* db) const noexcept { sqlite3_close_v2(db); }
};
using Db = std::unique_ptr<sqlite3, DbClose>;

struct StmtFinalize {
  void operator()(sqlite3_stmt* s) const noexcept { sqlite3_finalize(s); }
};

// A prepared statement kept for the life of the connection. `label` says in
// errors which operation on which file failed.
class Statement {
 public:
  Statement() = default;
  Statement(sqlite3* db, std::string_view sql, std::string label) : label_(std::move(label)) {
    sqlite3_stmt* s = nullptr;
    const int rc = sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()),
                                      SQLITE_PREPARE_PERSISTENT, &s, nullptr);
    stmt_.reset(s);
    if (rc != SQLITE_OK) throw_sqlite(db, rc, label_);
  }

  void bind_int(int i, std::int64_t v) { check(sqlite3_bind_int64(get(), i, v)); }
  void bind_double(int i, double v) { check(sqlite3_bind_double(get(), i, v)); }
  void bind_text(int i, std::string_view v) {
    check(sqlite3_bind_text64(get(), i, v.data(), v.size(), SQLITE_TRANSIENT, SQLITE_UTF8));
  }
  void bind_null(int i) { check(sqlite3_bind_null(get(), i)); }

  // True while a row is available.
  bool step() {
    const int rc = sqlite3_step(get());
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw_sqlite(sqlite3_db_handle(get()), rc, label_);
  }
  void run() {
    while (step()) {
    }
  }

  [[nodiscard]] std::int64_t col_int(int i) const { return sqlite3_column_int64(get(), i); }
  [[nodiscard]] double col_double(int i) const { return sqlite3_column_double(get(), i); }
  [[nodiscard]] bool col_null(int i) const { return sqlite3_column_type(get(), i) == SQLITE_NULL; }
  [[nodiscard]] std::string col_text(int i) const {
    const auto* p = sqlite3_column_text(get(), i);
    const int n = sqlite3_column_bytes(get(), i);
    return p ? std::string(reinterpret_cast<const char*>(p), static_cast<std::size_t>(n)) : std::string{};
  }

  void reset() noexcept {
    if (!stmt_) return;
    sqlite3_reset(stmt_.get());
    sqlite3_clear_bindings(stmt_.get());
  }
  [[nodiscard]] sqlite3_stmt* get() const {
    if (!stmt_) throw ArchiveError(Kind::usage, "statement not prepared");
    return stmt_.get();
  }

 private:
  void check(int rc) {
    if (rc != SQLITE_OK) throw_sqlite(sqlite3_db_handle(get()), rc, label_);
  }
  std::unique_ptr<sqlite3_stmt, StmtFinalize> stmt_;
  std::string label_;
};

// Leaves a statement reset whatever happens: a half-stepped SELECT would
// keep a read transaction open and stall WAL checkpoints.
class Use {
 public:
  explicit Use(Statement& s) : s_(s) {}
  ~Use() { s_.reset(); }
  Use(const Use&) = delete;
  Use& operator=(const Use&) = delete;
  Statement* operator->() { return &s_; }

 private:
  Statement& s_;
};

// What a solve found, as insert_solution numbers its parameters (?2-?13 hop to
// synodic_hop, ?16 solution_json, ?18 rank, ?19 revolutions); replace_duplicate uses
// the same numbers.
void bind_found(Statement& s, const SolutionRecord& r) {
  s.bind_int(2, r.hop);
  s.bind_double(3, r.wall_time_s);
  s.bind_double(4, r.objective);
  s.bind_double(5, r.final_mass_kg);
  s.bind_double(6, r.t0_jd);
  s.bind_double(7, r.tf_jd);
  s.bind_double(8, r.tof_days);
  s.bind_double(9, r.constraint_norm);
  s.bind_int(10, r.ddp_iterations);
  s.bind_double(11, r.solve_time_s);
  s.bind_text(12, r.perturbation);
  s.bind_int(13, r.synodic_hop ? 1 : 0);
  s.bind_text(16, r.solution_json);
  s.bind_int(18, r.rank);
  if (r.revolutions)
    s.bind_double(19, *r.revolutions);
  else
    s.bind_null(19);
}

std::string one_value(sqlite3* db, std::string_view sql, const std::string& label) {
  Statement s(db, sql, label);
  Use u(s);
  return u->step() ? u->col_text(0) : std::string{};
}

std::string utc_now_iso() {
  using namespace std::chrono;
  const auto ms = duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
  const std::time_t secs = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  return fmt::format("{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:03}Z", tm.tm_year + 1900, tm.tm_mon + 1,
                     tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms % 1000);
}

std::string this_hostname() {
  std::array<char, 256> buf{};
  if (gethostname(buf.data(), buf.size() - 1) != 0) return "unknown";
  return buf.data();
}

// Whether `pid` on this host may still be running the run it began.
bool process_alive(std::int64_t pid) {
  if (pid <= 0 || pid == static_cast<std::int64_t>(getpid())) return true;
  if (pid > std::numeric_limits<pid_t>::max()) return false;
  return kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

// Decides from the raw file header, before SQLite touches the file, whether
// it can be a Spiral archive at all: SQLite never opens a foreign file, so
// it cannot create journals next to it or roll back its hot journal.
void check_header(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw ArchiveError(Kind::not_an_archive, fmt::format("'{}' is not a regular file", path.string()));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ArchiveError(Kind::database, fmt::format("cannot read '{}'", path.string()));
  std::array<unsigned char, 100> h{};
  in.read(reinterpret_cast<char*>(h.data()), h.size());
  const auto n = in.gcount();
  if (n == 0)
    throw ArchiveError(Kind::not_an_archive,
                       fmt::format("'{}' is an empty file, not a Spiral archive (Spiral never leaves one "
                                   "empty); refusing to write to it",
                                   path.string()));
  static constexpr char kMagic[] = "SQLite format 3";  // 16 bytes with the NUL
  if (n < static_cast<std::streamsize>(h.size()) || std::memcmp(h.data(), kMagic, sizeof kMagic) != 0)
    throw ArchiveError(Kind::not_an_archive,
                       fmt::format("'{}' is not an SQLite database, so not a Spiral archive", path.string()));
  // The application id sits big-endian at offset 68 of the header. An
  // archive is published only once fully checkpointed (create_archive), and
  // the id never changes, so the main file's header always carries it.
  const std::uint32_t app = (std::uint32_t{h[68]} << 24) | (std::uint32_t{h[69]} << 16) |
                            (std::uint32_t{h[70]} << 8) | std::uint32_t{h[71]};
  if (app != static_cast<std::uint32_t>(kApplicationId))
    throw ArchiveError(Kind::not_an_archive,
                       fmt::format("'{}' is an SQLite database but not a Spiral archive "
                                   "(application_id {:#010x}, Spiral's is {:#010x})",
                                   path.string(), app, static_cast<std::uint32_t>(kApplicationId)));
}

// Reads (never writes) the schema marks of an open connection; returns the
// schema version (kSchemaVersion, or 1, which a writer migrates).
int verify_schema(sqlite3* db, const std::filesystem::path& path) {
  const std::string where = fmt::format("checking '{}'", path.string());
  try {
    const auto app = std::stoll(one_value(db, "PRAGMA application_id", where));
    if (app != kApplicationId)
      throw ArchiveError(Kind::not_an_archive,
                         fmt::format("'{}' is not a Spiral archive (application_id {:#010x})", path.string(),
                                     static_cast<std::uint32_t>(app)));
    if (one_value(db, "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'meta'", where) != "1")
      throw ArchiveError(Kind::not_an_archive,
                         fmt::format("'{}' carries Spiral's application id but has no meta table: "
                                     "not a Spiral archive, or a damaged one",
                                     path.string()));
    const auto version = one_value(db, "SELECT value FROM meta WHERE key = 'schema_version'", where);
    if (version.empty())
      throw ArchiveError(Kind::not_an_archive,
                         fmt::format("'{}' has a meta table without a schema_version", path.string()));
    if (version != std::to_string(kSchemaVersion) && version != "1" && version != "2")
      throw ArchiveError(Kind::incompatible_version,
                         fmt::format("'{}' is a Spiral archive of schema version {}; this program reads "
                                     "versions 1 to {} only",
                                     path.string(), version, kSchemaVersion));
    return version == "1" ? 1 : version == "2" ? 2 : kSchemaVersion;
  } catch (const ArchiveError& e) {
    // A header that looks like SQLite over a body that is not (truncated,
    // corrupt) surfaces here as NOTADB or CORRUPT.
    if (e.kind() == Kind::database && (e.sqlite_code() & 0xff) == SQLITE_CORRUPT)
      throw ArchiveError(Kind::not_an_archive, e.what(), e.sqlite_code());
    throw;
  }
}

// An SQLite URI naming `path`, for query parameters such as immutable=1.
std::string file_uri(const std::filesystem::path& path) {
  std::string out = "file:";
  for (unsigned char c : std::filesystem::absolute(path).string()) {
    const bool plain = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                       std::strchr("/._-~", c) != nullptr;
    out += plain ? std::string(1, static_cast<char>(c)) : fmt::format("%{:02X}", c);
  }
  return out;
}

// Opens `path` always through a URI built from it, so that a file name such
// as "file:u.db" is a file name whatever SQLite's compile-time URI default;
// `query` ("immutable=1", "mode=ro") is appended to the URI.
Db open_db(const std::filesystem::path& path, int flags, std::chrono::milliseconds busy, std::string_view query = {}) {
  sqlite3* raw = nullptr;
  std::string name = file_uri(path);
  if (!query.empty()) name += fmt::format("?{}", query);
  const int rc = sqlite3_open_v2(name.c_str(), &raw, flags | SQLITE_OPEN_URI, nullptr);
  Db db(raw);
  if (rc != SQLITE_OK) throw_sqlite(db.get(), rc, fmt::format("opening '{}'", path.string()));
  sqlite3_extended_result_codes(db.get(), 1);
  sqlite3_busy_timeout(db.get(), static_cast<int>(std::clamp<std::int64_t>(busy.count(), 0, INT32_MAX)));
  return db;
}

// Checks the meta table of an existing file without creating anything next
// to it. Without a -wal file every committed page is in the main file, so an
// immutable connection can read it and SQLite makes no -wal/-shm (a plain
// read-only connection would leave both behind a refused file). A
// checkpoint racing that read could make SQLite fail spuriously, so an
// SQLite error (not a refusal on content) is settled by a plain read-only
// connection.
void verify_read_only(const std::filesystem::path& path, std::chrono::milliseconds busy) {
  std::filesystem::path wal = path;
  wal += "-wal";
  std::error_code ec;
  if (!std::filesystem::exists(wal, ec) && !ec) {
    try {
      Db db = open_db(path, SQLITE_OPEN_READONLY, busy, "immutable=1");
      verify_schema(db.get(), path);
      return;
    } catch (const ArchiveError& e) {
      if (e.sqlite_code() == 0) throw;
    }
  }
  Db db = open_db(path, SQLITE_OPEN_READONLY, busy);
  verify_schema(db.get(), path);
}

// The connection of a read-only Archive, which never writes beside the file
// either. Without a -wal file every committed page is in the main file and
// an immutable connection reads it without creating -wal or -shm (the
// directory may be read-only). With a -wal file a writer is active or died:
// its pages are read through the existing -wal and -shm (SQLite opens the
// -shm read-only when it cannot write it).
Db open_reader(const std::filesystem::path& path, std::chrono::milliseconds busy) {
  std::filesystem::path wal = path;
  wal += "-wal";
  std::error_code ec;
  if (!std::filesystem::exists(wal, ec) && !ec) return open_db(path, SQLITE_OPEN_READONLY, busy, "immutable=1");
  return open_db(path, SQLITE_OPEN_READONLY, busy);
}

// A writer creates -wal and -shm beside the archive: refuse a directory it
// cannot write to, naming it, before SQLite fails with a vaguer message.
void require_writable_directory(const std::filesystem::path& path) {
  const std::filesystem::path dir = std::filesystem::absolute(path).parent_path();
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    throw ArchiveError(Kind::not_found,
                       fmt::format("cannot write '{}': directory '{}' does not exist", path.string(), dir.string()));
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw ArchiveError(Kind::read_only,
                       fmt::format("cannot write '{}': directory '{}' is not writable ({}); a reader needs no "
                                   "write access, a writer needs it for the -wal and -shm files",
                                   path.string(), dir.string(), std::strerror(errno)));
}

void exec(sqlite3* db, const char* sql, std::string_view context) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql, nullptr, nullptr, &err);
  sqlite3_free(err);  // the connection's errmsg says the same
  if (rc != SQLITE_OK) throw_sqlite(db, rc, context);
}

// Version 3 layout (version 1 had no solutions.duplicates, version 2 no solutions.rank and
// solutions.revolutions). NaN binds as NULL in SQLite, so NOT NULL refuses it;
// x - x is NULL for +-Inf (Inf - Inf = NaN), so "(x - x) IS 0.0" refuses
// infinities. These guard against writers other than this class.
constexpr const char* kSchemaSql = R"sql(
CREATE TABLE meta (
  key   TEXT PRIMARY KEY NOT NULL,
  value TEXT NOT NULL
);
CREATE TABLE runs (
  id              INTEGER PRIMARY KEY AUTOINCREMENT,
  config_text     TEXT NOT NULL,
  seed            INTEGER NOT NULL,
  program_version TEXT NOT NULL,
  started_at      TEXT NOT NULL,
  ended_at        TEXT,
  status          TEXT NOT NULL CHECK (status IN ('running', 'finished', 'interrupted', 'failed')),
  hostname        TEXT NOT NULL,
  pid             INTEGER NOT NULL,
  notes           TEXT NOT NULL DEFAULT ''
);
CREATE TABLE solutions (
  id              INTEGER PRIMARY KEY AUTOINCREMENT,
  run_id          INTEGER NOT NULL REFERENCES runs(id),
  hop             INTEGER NOT NULL CHECK (hop >= 0),
  wall_time_s     REAL NOT NULL CHECK ((wall_time_s - wall_time_s) IS 0.0 AND wall_time_s >= 0),
  objective       REAL NOT NULL CHECK ((objective - objective) IS 0.0),
  final_mass_kg   REAL NOT NULL CHECK ((final_mass_kg - final_mass_kg) IS 0.0),
  t0_jd           REAL NOT NULL CHECK ((t0_jd - t0_jd) IS 0.0),
  tf_jd           REAL NOT NULL CHECK ((tf_jd - tf_jd) IS 0.0),
  tof_days        REAL NOT NULL CHECK ((tof_days - tof_days) IS 0.0),
  constraint_norm REAL NOT NULL CHECK ((constraint_norm - constraint_norm) IS 0.0 AND constraint_norm >= 0),
  ddp_iterations  INTEGER NOT NULL CHECK (ddp_iterations >= 0),
  solve_time_s    REAL NOT NULL CHECK ((solve_time_s - solve_time_s) IS 0.0 AND solve_time_s >= 0),
  perturbation    TEXT NOT NULL,
  synodic_hop     INTEGER NOT NULL CHECK (synodic_hop IN (0, 1)),
  parent_id       INTEGER REFERENCES solutions(id),
  created_at      TEXT NOT NULL,
  solution_json   TEXT NOT NULL,
  duplicates      INTEGER NOT NULL DEFAULT 0 CHECK (duplicates >= 0),
  rank            INTEGER NOT NULL DEFAULT 0 CHECK (rank >= 0),
  revolutions     REAL CHECK (revolutions IS NULL OR ((revolutions - revolutions) IS 0.0 AND revolutions > 0))
);
CREATE INDEX solutions_objective ON solutions(objective);
CREATE INDEX solutions_final_mass ON solutions(final_mass_kg);
CREATE INDEX solutions_t0 ON solutions(t0_jd);
CREATE INDEX solutions_tof ON solutions(tof_days);
CREATE INDEX solutions_run ON solutions(run_id);
)sql";

// Version 1 -> 2, in one transaction: the duplicates count, and solution
// documents no longer repeat their run's configuration text (see
// SolutionRecord::solution_json).
constexpr const char* kMigrate1To2Sql = R"sql(
ALTER TABLE solutions ADD COLUMN duplicates INTEGER NOT NULL DEFAULT 0 CHECK (duplicates >= 0);
UPDATE solutions SET solution_json = json_remove(solution_json, '$.config')
  WHERE json_valid(solution_json) AND json_type(solution_json, '$.config') = 'text'
    AND json_extract(solution_json, '$.config') = (SELECT config_text FROM runs WHERE runs.id = solutions.run_id);
UPDATE meta SET value = '2' WHERE key = 'schema_version';
)sql";

// Version 2 -> 3: the island (MPI rank) that found each solution, 0 for every earlier
// one; the number of revolutions of a many-revolution transfer, NULL for the others.
constexpr const char* kMigrate2To3Sql = R"sql(
ALTER TABLE solutions ADD COLUMN rank INTEGER NOT NULL DEFAULT 0 CHECK (rank >= 0);
ALTER TABLE solutions ADD COLUMN revolutions REAL CHECK (revolutions IS NULL OR ((revolutions - revolutions) IS 0.0 AND revolutions > 0));
UPDATE meta SET value = '3' WHERE key = 'schema_version';
)sql";

// Builds a complete archive under a unique name beside `path`, then
// publishes it with link(), which is atomic and never replaces an existing
// file. Other processes therefore see either no file or a finished archive,
// never an empty or half-initialized one. Returns false if another process
// published one first.
bool create_archive(const std::filesystem::path& path, std::chrono::milliseconds busy) {
  const std::string where = fmt::format("creating '{}'", path.string());
  std::string tmp;
  for (int attempt = 0;; ++attempt) {
    tmp = fmt::format("{}.creating-{}-{:08x}", path.string(), getpid(), std::random_device{}());
    // O_EXCL: the name is ours alone; mode 0666 lets the umask decide, as for any new file.
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0) {
      ::close(fd);
      break;
    }
    if (errno != EEXIST || attempt == 8) {
      // A missing or read-only directory is the caller's input, not a fault of the archive.
      const Kind k = errno == ENOENT || errno == ENOTDIR ? Kind::not_found
                     : errno == EACCES || errno == EROFS || errno == EPERM ? Kind::read_only
                                                                           : Kind::database;
      throw ArchiveError(k, fmt::format("{}: cannot create '{}': {}", where, tmp, std::strerror(errno)));
    }
  }
  struct Cleanup {
    const std::string& tmp;
    ~Cleanup() {
      for (const char* suffix : {"", "-wal", "-shm", "-journal"}) ::unlink((tmp + suffix).c_str());
    }
  } cleanup{tmp};
  {
    Db db = open_db(tmp, SQLITE_OPEN_READWRITE, busy);
    exec(db.get(), "BEGIN", where);
    exec(db.get(), kSchemaSql, where);
    exec(db.get(), fmt::format("PRAGMA application_id = {}", kApplicationId).c_str(), where);
    exec(db.get(),
         fmt::format("INSERT INTO meta (key, value) VALUES ('application', 'spiral'), "
                     "('schema_version', '{}'), ('created_at', '{}')",
                     kSchemaVersion, utc_now_iso())
             .c_str(),
         where);
    exec(db.get(), "COMMIT", where);
    if (one_value(db.get(), "PRAGMA journal_mode = WAL", where) != "wal")
      throw ArchiveError(Kind::database, fmt::format("{}: the file system does not support WAL journaling", where));
  }  // the last connection closes: the WAL is checkpointed into the file and removed
  if (::link(tmp.c_str(), path.c_str()) == 0) {
    // The new name must survive a power loss as well as the file.
    const int dir = ::open(std::filesystem::absolute(path).parent_path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dir >= 0) {
      ::fsync(dir);
      ::close(dir);
    }
    return true;
  }
  if (errno == EEXIST) return false;
  // File systems without hard links: rename, with a race against another
  // creator that link() would have excluded.
  std::error_code ec;
  if (std::filesystem::exists(path, ec)) return false;
  if (::rename(tmp.c_str(), path.c_str()) == 0) return true;
  throw ArchiveError(Kind::database, fmt::format("{}: cannot publish '{}': {}", where, tmp, std::strerror(errno)));
}

// The record's columns, solution_json last; a version-1 archive read as
// such has no duplicates column, a version-2 one no rank.
constexpr const char* kRecordColumns =
    "id, run_id, hop, wall_time_s, objective, final_mass_kg, t0_jd, tf_jd, tof_days, constraint_norm, "
    "ddp_iterations, solve_time_s, perturbation, synodic_hop, parent_id, created_at, duplicates, rank, revolutions";
constexpr const char* kRecordColumnsV2 =
    "id, run_id, hop, wall_time_s, objective, final_mass_kg, t0_jd, tf_jd, tof_days, constraint_norm, "
    "ddp_iterations, solve_time_s, perturbation, synodic_hop, parent_id, created_at, duplicates, 0, NULL";
constexpr const char* kRecordColumnsV1 =
    "id, run_id, hop, wall_time_s, objective, final_mass_kg, t0_jd, tf_jd, tof_days, constraint_norm, "
    "ddp_iterations, solve_time_s, perturbation, synodic_hop, parent_id, created_at, 0, 0, NULL";

SolutionRecord read_record(const Statement& s) {
  SolutionRecord r;
  r.id = s.col_int(0);
  r.run_id = s.col_int(1);
  r.hop = s.col_int(2);
  r.wall_time_s = s.col_double(3);
  r.objective = s.col_double(4);
  r.final_mass_kg = s.col_double(5);
  r.t0_jd = s.col_double(6);
  r.tf_jd = s.col_double(7);
  r.tof_days = s.col_double(8);
  r.constraint_norm = s.col_double(9);
  r.ddp_iterations = s.col_int(10);
  r.solve_time_s = s.col_double(11);
  r.perturbation = s.col_text(12);
  r.synodic_hop = s.col_int(13) != 0;
  if (!s.col_null(14)) r.parent_id = s.col_int(14);
  r.created_at = s.col_text(15);
  r.duplicates = s.col_int(16);
  r.rank = s.col_int(17);
  if (!s.col_null(18)) r.revolutions = s.col_double(18);
  r.solution_json = s.col_text(19);
  return r;
}

constexpr const char* kRunColumns =
    "id, config_text, seed, program_version, started_at, ended_at, status, hostname, pid, notes";

RunInfo read_run(const Statement& s) {
  RunInfo r;
  r.id = s.col_int(0);
  r.config_text = s.col_text(1);
  r.seed = std::bit_cast<std::uint64_t>(s.col_int(2));
  r.program_version = s.col_text(3);
  r.started_at = s.col_text(4);
  if (!s.col_null(5)) r.ended_at = s.col_text(5);
  r.status = parse_run_status(s.col_text(6));
  r.hostname = s.col_text(7);
  r.pid = s.col_int(8);
  r.notes = s.col_text(9);
  return r;
}

[[noreturn]] void invalid(const std::string& message) { throw ArchiveError(Kind::invalid_record, message); }

// A JSON number too large for a double parses to Inf and would be written
// back as null: refuse it like a non-finite column.
void require_finite_numbers(const nlohmann::json& root) {
  std::vector<const nlohmann::json*> todo{&root};  // iterative: deep documents must not overflow the stack
  while (!todo.empty()) {
    const auto* j = todo.back();
    todo.pop_back();
    if (j->is_number_float() && !std::isfinite(j->get<double>()))
      invalid("solution_json contains a number that is not a finite double");
    if (j->is_structured())
      for (const auto& child : *j) todo.push_back(&child);
  }
}

void validate(const SolutionRecord& r) {
  const std::pair<const char*, double> reals[] = {
      {"wall_time_s", r.wall_time_s},   {"objective", r.objective}, {"final_mass_kg", r.final_mass_kg},
      {"t0_jd", r.t0_jd},               {"tf_jd", r.tf_jd},         {"tof_days", r.tof_days},
      {"constraint_norm", r.constraint_norm}, {"solve_time_s", r.solve_time_s}};
  for (const auto& [name, v] : reals)
    if (!std::isfinite(v)) invalid(fmt::format("solution field {} is {}: NaN and Inf never enter the archive", name, v));
  if (r.hop < 0) invalid(fmt::format("hop is {}, must be >= 0", r.hop));
  if (r.rank < 0) invalid(fmt::format("rank is {}, must be >= 0", r.rank));
  if (r.revolutions && !(std::isfinite(*r.revolutions) && *r.revolutions > 0))
    invalid(fmt::format("revolutions is {}, must be finite and > 0", *r.revolutions));
  if (r.duplicates < 0) invalid(fmt::format("duplicates is {}, must be >= 0", r.duplicates));
  if (r.ddp_iterations < 0) invalid(fmt::format("ddp_iterations is {}, must be >= 0", r.ddp_iterations));
  if (r.wall_time_s < 0) invalid(fmt::format("wall_time_s is {}, must be >= 0", r.wall_time_s));
  if (r.solve_time_s < 0) invalid(fmt::format("solve_time_s is {}, must be >= 0", r.solve_time_s));
  if (r.constraint_norm < 0) invalid(fmt::format("constraint_norm is {}, a norm is >= 0", r.constraint_norm));
  try {
    require_finite_numbers(nlohmann::json::parse(r.solution_json));
  } catch (const nlohmann::json::exception& e) {
    invalid(fmt::format("solution_json is not valid JSON: {}", e.what()));
  }
}

void require_finite(std::optional<double> v, const char* name) {
  if (v && !std::isfinite(*v))
    throw ArchiveError(Kind::usage, fmt::format("filter bound {} is {}", name, *v));
}

struct Sql {
  std::string where;
  std::vector<std::variant<std::int64_t, double>> args;
};

Sql where_clause(const Filter& f) {
  require_finite(f.t0_jd.min, "t0_jd.min");
  require_finite(f.t0_jd.max, "t0_jd.max");
  require_finite(f.tof_days.min, "tof_days.min");
  require_finite(f.tof_days.max, "tof_days.max");
  require_finite(f.min_mass_kg, "min_mass_kg");
  Sql q;
  auto add = [&](const char* cond, std::variant<std::int64_t, double> v) {
    q.where += q.args.empty() ? " WHERE " : " AND ";
    q.where += cond;
    q.args.push_back(v);
  };
  if (f.run_id) add("run_id = ?", *f.run_id);
  if (f.t0_jd.min) add("t0_jd >= ?", *f.t0_jd.min);
  if (f.t0_jd.max) add("t0_jd <= ?", *f.t0_jd.max);
  if (f.tof_days.min) add("tof_days >= ?", *f.tof_days.min);
  if (f.tof_days.max) add("tof_days <= ?", *f.tof_days.max);
  if (f.min_mass_kg) add("final_mass_kg >= ?", *f.min_mass_kg);
  return q;
}

const char* order_by(Order o) {
  switch (o) {
    case Order::objective: return " ORDER BY objective ASC, id ASC";
    case Order::final_mass_desc: return " ORDER BY final_mass_kg DESC, id ASC";
    case Order::departure: return " ORDER BY t0_jd ASC, id ASC";
    case Order::tof: return " ORDER BY tof_days ASC, id ASC";
    case Order::id: return " ORDER BY id ASC";
  }
  return " ORDER BY id ASC";
}

nlohmann::json run_json(const RunInfo& r) {
  return {{"id", r.id},
          {"config_text", r.config_text},
          {"seed", r.seed},
          {"program_version", r.program_version},
          {"started_at", r.started_at},
          {"ended_at", r.ended_at ? nlohmann::json(*r.ended_at) : nlohmann::json(nullptr)},
          {"status", std::string(to_string(r.status))},
          {"hostname", r.hostname},
          {"pid", r.pid},
          {"notes", r.notes}};
}

}  // namespace

struct Archive::Impl {
  std::filesystem::path path;
  bool read_only = false;
  std::string hostname = this_hostname();
  Db db;  // declared before the statements so that it is closed after them
  Statement begin, commit, rollback;
  Statement insert_run, end_run, get_run, list_runs, running_runs, mark_interrupted;
  Statement insert_solution, get_solution, find_duplicate, count_duplicate, replace_duplicate;
  const char* record_columns = kRecordColumns;
  std::unordered_map<std::string, Statement> queries;  // keyed by SQL text
  std::vector<std::int64_t> open_runs;                  // begun here, not yet ended

  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  ~Impl() {
    if (!db || read_only) return;
    for (auto id : open_runs) {
      try {
        set_status(id, RunStatus::interrupted);
      } catch (...) {
        // Best effort: mark_stale_runs catches what is left 'running'.
      }
    }
  }

  std::string label(std::string_view op) const { return fmt::format("{} in '{}'", op, path.string()); }

  void prepare() {
    sqlite3* d = db.get();
    begin = Statement(d, "BEGIN IMMEDIATE", label("begin transaction"));
    commit = Statement(d, "COMMIT", label("commit"));
    rollback = Statement(d, "ROLLBACK", label("rollback"));
    insert_run = Statement(d,
                           "INSERT INTO runs (config_text, seed, program_version, started_at, status, "
                           "hostname, pid, notes) VALUES (?1, ?2, ?3, ?4, 'running', ?5, ?6, ?7)",
                           label("begin_run"));
    end_run = Statement(d, "UPDATE runs SET status = ?2, ended_at = ?3 WHERE id = ?1", label("end_run"));
    get_run = Statement(d, fmt::format("SELECT {} FROM runs WHERE id = ?1", kRunColumns), label("get_run"));
    list_runs = Statement(d, fmt::format("SELECT {} FROM runs ORDER BY id", kRunColumns), label("runs"));
    running_runs = Statement(d, "SELECT id, pid FROM runs WHERE status = 'running' AND hostname = ?1",
                             label("mark_stale_runs"));
    // ended_at of a killed run: the last time it is known to have been alive.
    mark_interrupted = Statement(d,
                                 "UPDATE runs SET status = 'interrupted', ended_at = COALESCE("
                                 "(SELECT max(created_at) FROM solutions WHERE run_id = ?1), started_at) "
                                 "WHERE id = ?1 AND status = 'running'",
                                 label("mark_stale_runs"));
    get_solution = Statement(d, fmt::format("SELECT {}, solution_json FROM solutions WHERE id = ?1", record_columns),
                             label("get"));
    if (read_only) return;  // writes only; a version-1 archive read as such has no duplicates column
    insert_solution = Statement(d,
                                "INSERT INTO solutions (run_id, hop, wall_time_s, objective, final_mass_kg, "
                                "t0_jd, tf_jd, tof_days, constraint_norm, ddp_iterations, solve_time_s, "
                                "perturbation, synodic_hop, parent_id, created_at, solution_json, duplicates, rank, revolutions) "
                                "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19)",
                                label("insert_solution"));
    // The earliest row of the run within the tolerances (t0_jd is indexed).
    find_duplicate = Statement(d,
                               "SELECT id FROM solutions WHERE run_id = ?1 AND t0_jd BETWEEN ?2 - ?5 AND ?2 + ?5 "
                               "AND tf_jd BETWEEN ?3 - ?5 AND ?3 + ?5 AND final_mass_kg BETWEEN ?4 - ?6 AND ?4 + ?6 "
                               "ORDER BY id LIMIT 1",
                               label("insert_solution"));
    count_duplicate = Statement(d, "UPDATE solutions SET duplicates = duplicates + 1 WHERE id = ?1",
                                label("insert_solution"));
    // A heavier duplicate takes the row's place: its fields but the id, run, parent and
    // creation time, with the count incremented (insert_or_count). Its parameters are
    // insert_solution's numbers (bind_found), ?1 the row's id.
    replace_duplicate = Statement(d,
                                  "UPDATE solutions SET hop = ?2, wall_time_s = ?3, objective = ?4, "
                                  "final_mass_kg = ?5, t0_jd = ?6, tf_jd = ?7, tof_days = ?8, constraint_norm = ?9, "
                                  "ddp_iterations = ?10, solve_time_s = ?11, perturbation = ?12, synodic_hop = ?13, "
                                  "solution_json = ?16, rank = ?18, revolutions = ?19, duplicates = duplicates + 1 "
                                  "WHERE id = ?1 AND final_mass_kg < ?5",
                                  label("insert_solution"));
  }

  void require_writable() const {
    if (read_only)
      throw ArchiveError(Kind::read_only, fmt::format("'{}' was opened read-only", path.string()));
  }

  // One write transaction. BEGIN IMMEDIATE takes the write lock up front, so
  // a competing writer waits in the busy handler instead of failing at the
  // first write with a lock upgrade that SQLite cannot wait for.
  template <class Body>
  void write(Body&& body) {
    require_writable();
    {
      Use u(begin);
      u->run();
    }
    try {
      body();
      Use u(commit);
      u->run();
    } catch (...) {
      // Some errors (SQLITE_FULL, IOERR) already rolled the transaction back.
      if (!sqlite3_get_autocommit(db.get())) {
        Use u(rollback);
        try {
          u->run();
        } catch (...) {
          // The original error is the one to report.
        }
      }
      throw;
    }
  }

  void set_status(std::int64_t id, RunStatus status) {
    write([&] {
      Use u(end_run);
      u->bind_int(1, id);
      u->bind_text(2, to_string(status));
      u->bind_text(3, utc_now_iso());
      u->run();
      if (sqlite3_changes(db.get()) == 0)
        throw ArchiveError(Kind::not_found, fmt::format("no run {} in '{}'", id, path.string()));
    });
  }

  Statement& cached(const std::string& sql, std::string_view op) {
    auto it = queries.find(sql);
    if (it == queries.end()) it = queries.emplace(sql, Statement(db.get(), sql, label(op))).first;
    return it->second;
  }

  // The INSERT of one validated record, inside a write transaction.
  std::int64_t insert_row(const SolutionRecord& r);

  static void bind_args(Use& u, const Sql& q) {
    int i = 1;
    for (const auto& a : q.args) {
      if (const auto* n = std::get_if<std::int64_t>(&a))
        u->bind_int(i++, *n);
      else
        u->bind_double(i++, std::get<double>(a));
    }
  }
};

Archive::Archive(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Archive::Archive(Archive&&) noexcept = default;
Archive& Archive::operator=(Archive&&) noexcept = default;
Archive::~Archive() = default;

Archive::Impl& Archive::impl() const {
  if (!impl_) throw ArchiveError(Kind::usage, "use of a moved-from Archive");
  return *impl_;
}

Archive Archive::open(const std::filesystem::path& path, OpenMode mode) {
  OpenOptions o;
  o.mode = mode;
  return open(path, o);
}

Archive Archive::open(const std::filesystem::path& path, const OpenOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->read_only = options.mode == OpenMode::read_only;
  const std::string where = fmt::format("opening '{}'", path.string());

  std::error_code ec;
  const bool existed = std::filesystem::exists(path, ec);
  if (ec) throw ArchiveError(Kind::database, fmt::format("{}: {}", where, ec.message()));
  if (existed && options.mode == OpenMode::create_new)
    throw ArchiveError(Kind::already_exists, fmt::format("'{}' already exists", path.string()));
  if (!existed) {
    if (options.mode == OpenMode::open_existing || options.mode == OpenMode::read_only)
      throw ArchiveError(Kind::not_found, fmt::format("no archive at '{}'", path.string()));
    if (!create_archive(path, options.busy_timeout) && options.mode == OpenMode::create_new)
      throw ArchiveError(Kind::already_exists, fmt::format("'{}' already exists", path.string()));
  }

  // A look at the header, then at the meta table, before any connection
  // that could write is opened. (A file we just created passes trivially,
  // and one another process published meanwhile is checked like any other.)
  check_header(path);
  verify_read_only(path, options.busy_timeout);

  if (!impl->read_only) require_writable_directory(path);
  impl->db = impl->read_only ? open_reader(path, options.busy_timeout)
                             : open_db(path, SQLITE_OPEN_READWRITE, options.busy_timeout);
  sqlite3* db = impl->db.get();
  int version = verify_schema(db, path);  // the file may have been replaced since the check
  if (impl->read_only && version == 1) impl->record_columns = kRecordColumnsV1;
  if (impl->read_only && version == 2) impl->record_columns = kRecordColumnsV2;
  if (!impl->read_only) {
    exec(db, "PRAGMA foreign_keys = ON", where);
    // Archives are created in WAL mode; this is per file and a no-op here,
    // kept so that an archive switched back by another tool returns to WAL.
    if (one_value(db, "PRAGMA journal_mode = WAL", where) != "wal")
      throw ArchiveError(Kind::database, fmt::format("{}: the file system does not support WAL journaling", where));
    exec(db,
         options.durability == Durability::power_loss ? "PRAGMA synchronous = FULL"
                                                      : "PRAGMA synchronous = NORMAL",
         where);
    if (version < kSchemaVersion) {
      exec(db, "BEGIN IMMEDIATE", where);
      try {
        // Another writer may have migrated it while this one waited for the lock.
        const int now = verify_schema(db, path);
        if (now == 1) exec(db, kMigrate1To2Sql, fmt::format("migrating '{}' to schema version 2", path.string()));
        if (now <= 2) exec(db, kMigrate2To3Sql, fmt::format("migrating '{}' to schema version 3", path.string()));
        exec(db, "COMMIT", where);
      } catch (...) {
        if (!sqlite3_get_autocommit(db)) sqlite3_exec(db, "ROLLBACK", nullptr, nullptr, nullptr);
        throw;
      }
    }
  }
  impl->prepare();
  return Archive(std::move(impl));
}

const std::filesystem::path& Archive::path() const { return impl().path; }
bool Archive::read_only() const { return impl().read_only; }

std::int64_t Archive::begin_run(const RunInfo& info) {
  auto& m = impl();
  std::int64_t id = 0;
  m.write([&] {
    Use u(m.insert_run);
    u->bind_text(1, info.config_text);
    u->bind_int(2, std::bit_cast<std::int64_t>(info.seed));
    u->bind_text(3, info.program_version);
    u->bind_text(4, info.started_at.empty() ? utc_now_iso() : info.started_at);
    u->bind_text(5, info.hostname.empty() ? m.hostname : info.hostname);
    u->bind_int(6, static_cast<std::int64_t>(getpid()));
    u->bind_text(7, info.notes);
    u->run();
    id = sqlite3_last_insert_rowid(m.db.get());
  });
  m.open_runs.push_back(id);
  return id;
}

std::int64_t Archive::import_run(const RunInfo& info) {
  auto& m = impl();
  m.require_writable();
  std::int64_t id = 0;
  m.write([&] {
    Statement st(m.db.get(),
                 "INSERT INTO runs (config_text, seed, program_version, started_at, ended_at, status, hostname, pid, "
                 "notes) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
                 m.label("import_run"));
    Use u(st);
    u->bind_text(1, info.config_text);
    u->bind_int(2, std::bit_cast<std::int64_t>(info.seed));
    u->bind_text(3, info.program_version);
    u->bind_text(4, info.started_at.empty() ? utc_now_iso() : info.started_at);
    if (info.ended_at)
      u->bind_text(5, *info.ended_at);
    else
      u->bind_null(5);
    const RunStatus status = info.status == RunStatus::running ? RunStatus::interrupted : info.status;
    u->bind_text(6, std::string(to_string(status)));
    u->bind_text(7, info.hostname.empty() ? m.hostname : info.hostname);
    u->bind_int(8, info.pid);
    u->bind_text(9, info.notes);
    u->run();
    id = sqlite3_last_insert_rowid(m.db.get());
  });
  return id;
}

void Archive::end_run(std::int64_t run_id, RunStatus status) {
  auto& m = impl();
  if (status == RunStatus::running)
    throw ArchiveError(Kind::usage, "end_run: 'running' is not an end status");
  m.set_status(run_id, status);
  std::erase(m.open_runs, run_id);
}

std::optional<RunInfo> Archive::get_run(std::int64_t run_id) const {
  auto& m = impl();
  Use u(m.get_run);
  u->bind_int(1, run_id);
  if (!u->step()) return std::nullopt;
  return read_run(m.get_run);
}

std::vector<RunInfo> Archive::runs() const {
  auto& m = impl();
  Use u(m.list_runs);
  std::vector<RunInfo> out;
  while (u->step()) out.push_back(read_run(m.list_runs));
  return out;
}

std::size_t Archive::mark_stale_runs() {
  auto& m = impl();
  std::size_t marked = 0;
  m.write([&] {
    std::vector<std::int64_t> dead;
    {
      Use u(m.running_runs);
      u->bind_text(1, m.hostname);
      while (u->step()) {
        const auto id = m.running_runs.col_int(0);
        if (!process_alive(m.running_runs.col_int(1)) && std::ranges::find(m.open_runs, id) == m.open_runs.end())
          dead.push_back(id);
      }
    }
    for (auto id : dead) {
      Use u(m.mark_interrupted);
      u->bind_int(1, id);
      u->run();
      marked += static_cast<std::size_t>(sqlite3_changes(m.db.get()));
    }
  });
  return marked;
}

std::int64_t Archive::insert_solution(const SolutionRecord& r) {
  auto& m = impl();
  m.require_writable();
  validate(r);
  std::int64_t id = 0;
  m.write([&] { id = m.insert_row(r); });
  return id;
}

Archive::Insert Archive::insert_or_count(const SolutionRecord& r, const DuplicateTolerance& tol) {
  auto& m = impl();
  m.require_writable();
  validate(r);
  if (!(tol.date_days >= 0.0 && std::isfinite(tol.date_days) && tol.mass_kg >= 0.0 && std::isfinite(tol.mass_kg)))
    throw ArchiveError(Kind::usage, fmt::format("duplicate tolerances {} d, {} kg: must be finite and >= 0",
                                                tol.date_days, tol.mass_kg));
  Insert out;
  m.write([&] {
    {
      Use u(m.find_duplicate);
      u->bind_int(1, r.run_id);
      u->bind_double(2, r.t0_jd);
      u->bind_double(3, r.tf_jd);
      u->bind_double(4, r.final_mass_kg);
      u->bind_double(5, tol.date_days);
      u->bind_double(6, tol.mass_kg);
      if (u->step()) out = {m.find_duplicate.col_int(0), true};
    }
    if (out.duplicate) {
      bool replaced = false;
      {
        Use u(m.replace_duplicate);
        u->bind_int(1, out.id);
        bind_found(m.replace_duplicate, r);
        u->run();
        replaced = sqlite3_changes(m.db.get()) > 0;
      }
      if (!replaced) {
        Use u(m.count_duplicate);
        u->bind_int(1, out.id);
        u->run();
      }
    } else {
      out.id = m.insert_row(r);
    }
  });
  return out;
}

std::int64_t Archive::Impl::insert_row(const SolutionRecord& r) {
  {
    Use u(insert_solution);
    u->bind_int(1, r.run_id);
    bind_found(insert_solution, r);
    if (r.parent_id)
      u->bind_int(14, *r.parent_id);
    else
      u->bind_null(14);
    u->bind_text(15, r.created_at.empty() ? utc_now_iso() : r.created_at);
    u->bind_int(17, r.duplicates);
    u->run();
  }
  return sqlite3_last_insert_rowid(db.get());
}

std::optional<SolutionRecord> Archive::get(std::int64_t id) const {
  auto& m = impl();
  Use u(m.get_solution);
  u->bind_int(1, id);
  if (!u->step()) return std::nullopt;
  return read_record(m.get_solution);
}

std::vector<SolutionRecord> Archive::query(const Filter& filter) const {
  auto& m = impl();
  const Sql q = where_clause(filter);
  std::string sql = fmt::format("SELECT {}, {} FROM solutions{}{}", m.record_columns,
                                filter.with_solution_json ? "solution_json" : "NULL", q.where,
                                order_by(filter.order));
  if (filter.limit) sql += " LIMIT ?";
  Statement& s = m.cached(sql, "query");
  Use u(s);
  Impl::bind_args(u, q);
  if (filter.limit)
    u->bind_int(static_cast<int>(q.args.size()) + 1,
                static_cast<std::int64_t>(std::min<std::size_t>(*filter.limit, INT64_MAX)));
  std::vector<SolutionRecord> out;
  while (u->step()) out.push_back(read_record(s));
  return out;
}

std::optional<SolutionRecord> Archive::best(const Filter& filter) const {
  Filter f = filter;
  f.limit = 1;
  auto rows = query(f);
  if (rows.empty()) return std::nullopt;
  return std::move(rows.front());
}

std::int64_t Archive::count(const Filter& filter) const {
  auto& m = impl();
  const Sql q = where_clause(filter);
  Statement& s = m.cached("SELECT count(*) FROM solutions" + q.where, "count");
  Use u(s);
  Impl::bind_args(u, q);
  u->step();
  return s.col_int(0);
}

bool Archive::integrity_check() const {
  auto& m = impl();
  Statement integrity(m.db.get(), "PRAGMA integrity_check", m.label("integrity_check"));
  std::vector<std::string> report;
  {
    Use u(integrity);
    while (u->step()) report.push_back(integrity.col_text(0));
  }
  if (report != std::vector<std::string>{"ok"}) return false;
  // integrity_check does not look at foreign keys.
  Statement fk(m.db.get(), "PRAGMA foreign_key_check", m.label("foreign_key_check"));
  Use u(fk);
  return !u->step();
}

nlohmann::json Archive::export_json(std::int64_t id) const {
  const auto r = get(id);
  if (!r) throw ArchiveError(Kind::not_found, fmt::format("no solution {} in '{}'", id, impl().path.string()));
  auto j = spiral::archive::export_json(*r);
  if (const auto run = get_run(r->run_id)) j["run"] = run_json(*run);
  return j;
}

std::uint64_t Archive::set_size_limit(std::optional<std::uint64_t> max_bytes) {
  auto& m = impl();
  const auto where = m.label("set_size_limit");
  const std::uint64_t page = std::stoull(one_value(m.db.get(), "PRAGMA page_size", where));
  // SQLite clamps the page count to its own maximum and to the current size.
  const std::uint64_t pages = max_bytes ? std::max<std::uint64_t>(*max_bytes / page, 1) : 0xfffffffeULL;
  const auto set = one_value(m.db.get(), fmt::format("PRAGMA max_page_count = {}", pages), where);
  return std::stoull(set) * page;
}

std::uint64_t Archive::size_bytes() const {
  auto& m = impl();
  const auto where = m.label("size_bytes");
  return std::stoull(one_value(m.db.get(), "PRAGMA page_count", where)) *
         std::stoull(one_value(m.db.get(), "PRAGMA page_size", where));
}

nlohmann::json export_json(const SolutionRecord& r) {
  nlohmann::json j = {{"format", "spiral-solution"},
                      {"archive_schema_version", kSchemaVersion},
                      {"id", r.id},
                      {"run_id", r.run_id},
                      {"hop", r.hop},
                      {"wall_time_s", r.wall_time_s},
                      {"objective", r.objective},
                      {"final_mass_kg", r.final_mass_kg},
                      {"t0_jd", r.t0_jd},
                      {"tf_jd", r.tf_jd},
                      {"tof_days", r.tof_days},
                      {"constraint_norm", r.constraint_norm},
                      {"ddp_iterations", r.ddp_iterations},
                      {"solve_time_s", r.solve_time_s},
                      {"perturbation", r.perturbation},
                      {"synodic_hop", r.synodic_hop},
                      {"parent_id", r.parent_id ? nlohmann::json(*r.parent_id) : nlohmann::json(nullptr)},
                      {"created_at", r.created_at},
                      {"duplicates", r.duplicates},
                      {"rank", r.rank},
                      {"revolutions", r.revolutions ? nlohmann::json(*r.revolutions) : nlohmann::json(nullptr)}};
  try {
    j["solution"] = nlohmann::json::parse(r.solution_json);
  } catch (const nlohmann::json::exception& e) {
    throw ArchiveError(Kind::invalid_record,
                       fmt::format("solution {}: solution_json is not valid JSON: {}", r.id, e.what()));
  }
  return j;
}

}  // namespace spiral::archive
