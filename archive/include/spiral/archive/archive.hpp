// The solution archive: every feasible local optimum that the basin-hopping
// search finds is stored in one SQLite file, together with the run that
// found it (its configuration text, seed and program version), so that any
// entry can be re-derived, filtered and plotted long after the search ended.
//
// The archive knows solutions, not solvers: a solution is a handful of
// numeric summary columns used for filtering plus an opaque JSON document
// (solution_json) that only the problem code interprets.
//
// Threading: an Archive object belongs to one thread. Concurrent solvers hand
// their results to a single writer (the search driver) which inserts them.
// Several Archive objects - in other threads or processes - may open the same
// file; SQLite's locking (WAL, BEGIN IMMEDIATE, busy timeout) serializes them.
//
// Durability: every insert is its own transaction in WAL mode, so a process
// killed at any instant (SIGKILL, OOM killer, scheduler time limit) leaves
// every committed row complete and the file consistent. A busy or full
// archive fails the one insert (ArchiveError busy / disk_full) and changes
// nothing; SolutionQueue (queue.hpp) holds results until it can write them.
//
// Reads never write: OpenMode::read_only opens the file without creating
// -wal or -shm beside it (an immutable connection when no writer left a
// -wal file), so an archive in a read-only directory is readable. A writer
// needs a writable directory. Paths are file names, never SQLite URIs.
//
// Never put an archive on a network file system (SQLite's locking and WAL
// shared memory need a local one), and never let two searches write one run.
//
// POSIX only. An Archive must not be used across fork(): a child process
// opens its own. Results of type nlohmann::json need <nlohmann/json.hpp> at
// the call site.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace spiral::archive {

// PRAGMA application_id of every Spiral archive: "SPRL" in ASCII.
inline constexpr std::int32_t kApplicationId = 0x5350524C;
// Version of the table layout this code writes. Version 1 archives (no
// duplicates column) and version 2 ones (no rank and revolutions columns) are read as
// they are and migrated by the first writer.
inline constexpr int kSchemaVersion = 3;

class ArchiveError : public std::runtime_error {
 public:
  enum class Kind {
    not_an_archive,        // not SQLite, or SQLite that is not a Spiral archive
    incompatible_version,  // a Spiral archive of another schema version
    not_found,             // no such file, run or solution
    already_exists,        // OpenMode::create_new on an existing path
    invalid_record,        // NaN/Inf, malformed JSON, dangling run/parent id, ...
    disk_full,             // SQLITE_FULL (disk full or size limit reached)
    busy,                  // lock not obtained within the busy timeout
    read_only,             // write through a read-only archive
    usage,                 // e.g. use of a moved-from Archive
    database,              // any other SQLite or I/O error
  };
  ArchiveError(Kind kind, const std::string& message, int sqlite_code = 0);
  [[nodiscard]] Kind kind() const noexcept { return kind_; }
  // The extended SQLite result code, or 0 when the error is not SQLite's.
  [[nodiscard]] int sqlite_code() const noexcept { return sqlite_code_; }

 private:
  Kind kind_;
  int sqlite_code_;
};

enum class OpenMode {
  open_or_create,  // create a new archive if the path does not exist
  create_new,      // the path must not exist
  open_existing,   // the path must be an existing Spiral archive
  read_only,       // existing archive, no writes (for the CLI and plotting)
};

enum class Durability {
  // synchronous=NORMAL: in WAL mode a commit is on its way to the OS page
  // cache when it returns, so it survives the death of the process; a power
  // loss or kernel panic may lose the last commits, never consistency.
  process_crash,
  // synchronous=FULL: the WAL is fsynced at every commit, so a commit also
  // survives a power loss. One fsync (~ms) per solution is negligible next to
  // a DDP solve of seconds, hence the default.
  power_loss,
};

struct OpenOptions {
  OpenMode mode = OpenMode::open_or_create;
  Durability durability = Durability::power_loss;
  // How long to wait for another connection's write lock before failing.
  std::chrono::milliseconds busy_timeout{10'000};
};

enum class RunStatus { running, finished, interrupted, failed };
[[nodiscard]] std::string_view to_string(RunStatus status);
[[nodiscard]] RunStatus parse_run_status(std::string_view text);  // throws ArchiveError

struct RunInfo {
  std::int64_t id = 0;          // assigned by begin_run
  std::string config_text;      // the configuration file, verbatim
  std::uint64_t seed = 0;       // stored as the same 64 bits in an SQLite INTEGER
  std::string program_version;
  std::string started_at;       // ISO 8601 UTC; begin_run fills it in when empty
  std::optional<std::string> ended_at;
  RunStatus status = RunStatus::running;
  std::string hostname;         // begin_run fills it in when empty
  std::int64_t pid = 0;         // process that began the run; set by begin_run
  std::string notes;
};

struct SolutionRecord {
  std::int64_t id = 0;              // assigned by insert_solution
  std::int64_t run_id = 0;          // must name an existing run
  std::int64_t hop = 0;             // basin-hopping iteration, >= 0
  double wall_time_s = 0.0;         // since the run started, >= 0
  double objective = 0.0;           // minimized by the solver
  double final_mass_kg = 0.0;
  // Departure and arrival, Julian dates; a transfer without an epoch (the CRTBP's)
  // has t0_jd = 0 and tf_jd = its time of flight in days.
  double t0_jd = 0.0;
  double tf_jd = 0.0;
  double tof_days = 0.0;
  double constraint_norm = 0.0;     // ||psi||, >= 0
  std::int64_t ddp_iterations = 0;  // >= 0
  double solve_time_s = 0.0;        // >= 0
  std::string perturbation;         // 'initial', 'pareto', 'cauchy', 'uniform', 'restart', ...
  bool synodic_hop = false;
  std::optional<std::int64_t> parent_id;  // the solution this one was perturbed from
  std::string created_at;           // ISO 8601 UTC; insert_solution fills it in when empty
  std::string solution_json;        // the full solution; must be valid JSON, stored verbatim
  // Later optima of the same run counted as this one by insert_or_count.
  std::int64_t duplicates = 0;
  // The island (MPI rank) whose search found it; 0 without MPI. With hop, it names the
  // solve within the run.
  std::int64_t rank = 0;
  // A many-revolution transfer's number of revolutions (N_rev); unset for the others.
  std::optional<double> revolutions;

  friend bool operator==(const SolutionRecord&, const SolutionRecord&) = default;
};

// Inclusive bounds; an unset side is unbounded.
struct Range {
  std::optional<double> min;
  std::optional<double> max;
};

enum class Order {
  objective,        // ascending: the best solution first
  final_mass_desc,  // heaviest arrival first
  departure,        // earliest t0 first
  tof,              // shortest flight first
  id,               // insertion order
};

struct Filter {
  std::optional<std::int64_t> run_id;
  Range t0_jd;                       // departure window
  Range tof_days;
  std::optional<double> min_mass_kg;
  std::optional<std::size_t> limit;  // unset: all matches
  Order order = Order::objective;    // ties are broken by id
  bool with_solution_json = true;    // false leaves solution_json empty (cheap listings)
};

// Two optima of one run are the same when both dates and the final mass
// agree within these (inclusive) tolerances.
struct DuplicateTolerance {
  double date_days = 1e-3;  // t0_jd and tf_jd, days (86 s)
  double mass_kg = 1e-3;
};

class Archive {
 public:
  // Opening never modifies a file that is not a Spiral archive of this
  // schema version: its header and meta table are checked read-only first,
  // and it is refused with ArchiveError{not_an_archive | incompatible_version}.
  // A new archive is built under a temporary name and linked into place, so
  // processes racing to create the same path all end up sharing one archive.
  [[nodiscard]] static Archive open(const std::filesystem::path& path,
                                    OpenMode mode = OpenMode::open_or_create);
  [[nodiscard]] static Archive open(const std::filesystem::path& path, const OpenOptions& options);

  Archive(Archive&&) noexcept;
  Archive& operator=(Archive&&) noexcept;
  Archive(const Archive&) = delete;
  Archive& operator=(const Archive&) = delete;
  // Runs begun through this object and not ended are marked 'interrupted'.
  ~Archive();

  [[nodiscard]] const std::filesystem::path& path() const;
  [[nodiscard]] bool read_only() const;

  // Runs. begin_run ignores info.id, info.pid, info.status and info.ended_at.
  std::int64_t begin_run(const RunInfo& info);
  // A run copied from another archive (merge.hpp): every field of `info` but its id is
  // stored as given (pid, status, ended_at included), and it is not one of this
  // object's open runs. A 'running' run is stored as 'interrupted': in the copy nothing
  // runs it. Returns the new id.
  std::int64_t import_run(const RunInfo& info);
  void end_run(std::int64_t run_id, RunStatus status);  // status must not be 'running'
  [[nodiscard]] std::optional<RunInfo> get_run(std::int64_t run_id) const;
  [[nodiscard]] std::vector<RunInfo> runs() const;
  // Marks as 'interrupted' every 'running' run begun on this host by a
  // process that no longer exists (killed, crashed); its ended_at becomes the
  // time of its last solution. Runs of other hosts are left alone: their
  // liveness cannot be known from here. Returns the number of runs marked.
  std::size_t mark_stale_runs();

  // One transaction per call; on any error nothing is written and the
  // ArchiveError says why. Returns the new solution id.
  std::int64_t insert_solution(const SolutionRecord& record);
  // As insert_solution, unless a solution of the same run lies within `tol`
  // of the record: then that row's duplicates count is incremented instead
  // (one transaction either way) and its id returned with duplicate = true.
  // A duplicate heavier than the row (final_mass_kg) takes its place, keeping
  // the row's id, run, parent and creation time: each row holds the best of
  // the optima counted on it, so a search's best is never only a count.
  struct Insert {
    std::int64_t id = 0;
    bool duplicate = false;
  };
  Insert insert_or_count(const SolutionRecord& record, const DuplicateTolerance& tol = {});

  [[nodiscard]] std::optional<SolutionRecord> get(std::int64_t id) const;
  [[nodiscard]] std::vector<SolutionRecord> query(const Filter& filter = {}) const;
  // The first match in filter.order (filter.limit is ignored).
  [[nodiscard]] std::optional<SolutionRecord> best(const Filter& filter = {}) const;
  // Matches of the filter, ignoring limit and order.
  [[nodiscard]] std::int64_t count(const Filter& filter = {}) const;

  // PRAGMA integrity_check is "ok" and no foreign key dangles.
  [[nodiscard]] bool integrity_check() const;

  // The record with its run's metadata and the solution parsed.
  [[nodiscard]] nlohmann::json export_json(std::int64_t id) const;

  // Caps the file size (rounded down to whole pages, never below the current
  // size); inserts beyond it fail like a full disk. std::nullopt removes the
  // cap. Per connection, not stored in the file. Returns the effective cap.
  std::uint64_t set_size_limit(std::optional<std::uint64_t> max_bytes);
  [[nodiscard]] std::uint64_t size_bytes() const;

 private:
  struct Impl;
  explicit Archive(std::unique_ptr<Impl> impl);
  Impl& impl() const;
  std::unique_ptr<Impl> impl_;
};

// The record's columns as JSON, with "solution" holding solution_json parsed.
[[nodiscard]] nlohmann::json export_json(const SolutionRecord& record);

// Proleptic Gregorian calendar date "YYYY-MM-DD" of a Julian date, taken as
// given (no time-scale conversion).
[[nodiscard]] std::string jd_to_iso_date(double jd);

using DateFormatter = std::function<std::string(double jd)>;
// An aligned text table for the CLI: id, run, hop, final mass kg, departure,
// arrival, TOF days, ||psi||, iterations, found at (s). Dates use
// jd_to_iso_date unless a formatter is given; a record with t0_jd = 0 (no epoch) has
// "-" for both.
[[nodiscard]] std::string format_table(const std::vector<SolutionRecord>& records,
                                       const DateFormatter& date = {});

}  // namespace spiral::archive
