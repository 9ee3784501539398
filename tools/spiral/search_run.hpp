// What the one-process searches share (manyrev_search.cpp over the number of revolutions,
// crtbp_search.cpp over a CRTBP transfer's controls): the command line's overrides, the
// archive's opening, MBH's stop criteria, and the end of a run (the queue drained, the run
// marked, the exit status of run_search in search.hpp).
#pragma once

#include "hop_log.hpp"
#include "search.hpp"
#include "signals.hpp"

#include <spiral/archive/archive.hpp>
#include <spiral/archive/queue.hpp>
#include <spiral/islands/transport.hpp>
#include <spiral/mbh/mbh.hpp>
#include <spiral/search/sink.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <string_view>

namespace spiral::tool {

// Refused under mpirun (the islands are the date search's); `what` names the search.
inline void refuse_mpirun(std::string_view what) {
  if (islands::launched_by_mpi())
    throw ToolBadInput(fmt::format("mpirun: the islands run the date search (kind = \"search\"); {} runs as one "
                                   "process", what));
}

// --shard refused (no departure window), the other flags in range, --hop-log writable.
inline void check_one_process_args(const SearchArgs& args, std::string_view what) {
  if (!args.shard.empty())
    throw ToolBadInput(fmt::format("--shard = {}: {} has no departure window to share out", args.shard, what));
  check_search_args(args);
  if (!args.hop_log.empty()) HopLog::check_path(args.hop_log);
}

// --minutes, --hops and --seed over a [search] table's minutes, max_hops and seed.
template <class SearchOptions>
void apply_search_args(const SearchArgs& args, SearchOptions& so) {
  if (args.minutes) so.minutes = *args.minutes;
  if (args.hops) so.max_hops = *args.hops;
  if (args.seed) so.seed = static_cast<std::uint64_t>(*args.seed);
}

// The archive of a search: created unless --resume, which needs it to exist.
inline archive::OpenOptions search_open_options(bool resume) {
  archive::OpenOptions oo;
  oo.mode = resume ? archive::OpenMode::open_existing : archive::OpenMode::open_or_create;
  oo.busy_timeout = std::chrono::milliseconds(250);
  return oo;
}

// MBH's stop criteria from a [search] table (max_hops, minutes, max_hops_without_improvement,
// seed), one solve at a time (a seed reproduces a search), no history kept, and a stop on
// a signal.
template <class SearchOptions>
void set_search_stops(mbh::Options& mo, const SearchOptions& so) {
  mo.max_hops = so.max_hops;
  mo.max_seconds = so.minutes > 0 ? so.minutes * 60.0 : std::numeric_limits<double>::infinity();
  mo.max_hops_without_improvement = so.max_hops_without_improvement;
  mo.seed = so.seed;
  mo.concurrency = 1;
  mo.history_limit = 0;
  mo.stop_requested = [] { return stop_signalled(); };
}

// Marks the archive's stale runs and begins this one (its config text, seed and notes).
inline std::int64_t begin_search_run(archive::Archive& archive, const std::string& config_text, std::uint64_t seed,
                                     const std::string& notes) {
  archive.mark_stale_runs();
  archive::RunInfo info;
  info.config_text = config_text;
  info.seed = seed;
  info.program_version = kProgramVersion;
  info.notes = notes;
  return archive.begin_run(info);
}

// An archive record's fields from a hop (run, hop, objective, ||psi||, iterations, times,
// and the perturbation: "initial" for the first solve); the caller adds the mass, dates,
// time of flight and solution.
inline archive::SolutionRecord hop_record(const mbh::Event& e, std::int64_t run_id, double wall_time_s,
                                          const std::string& distribution) {
  archive::SolutionRecord rec;
  rec.run_id = run_id;
  rec.hop = e.hop;
  rec.wall_time_s = wall_time_s;
  rec.objective = e.result.objective;
  rec.constraint_norm = e.result.constraint_norm;
  rec.ddp_iterations = e.result.iterations;
  rec.solve_time_s = e.result.seconds;
  rec.perturbation = e.kind == mbh::EventKind::Initial ? "initial" : distribution;
  return rec;
}

// A hop-log line's common fields (hop_log.hpp): time, rank 0, kind, hop, restart, and in
// "result" the solve's iterations, seconds, ||psi|| (null when not finite) and error.
inline nlohmann::json hop_line(double time_s, const mbh::Event& e) {
  nlohmann::json line;
  line["time_s"] = time_s;
  line["rank"] = 0;
  line["kind"] = "hop";
  line["hop"] = e.hop;
  line["restart"] = e.restart;
  nlohmann::json r;
  r["iterations"] = e.result.iterations;
  r["seconds"] = e.result.seconds;
  r["constraint_norm"] = std::isfinite(e.result.constraint_norm) ? nlohmann::json(e.result.constraint_norm)
                                                                  : nlohmann::json();
  if (!e.result.error.empty()) r["error"] = e.result.error;
  line["result"] = std::move(r);
  return line;
}

// The closing fields of a hop-log line: feasible, accepted, the archive id (null when not
// archived) and the best mass so far (null before the first feasible result).
inline void close_hop_line(nlohmann::json& line, bool feasible, const mbh::Event& e,
                           const std::shared_ptr<const archive::Ticket>& ticket, int feasible_count, double best_kg) {
  line["feasible"] = feasible;
  line["accepted"] = e.accepted;
  line["archive_id"] = ticket && ticket->id > 0 ? nlohmann::json(ticket->id) : nlohmann::json();
  line["best_kg"] = feasible_count > 0 ? nlohmann::json(best_kg) : nlohmann::json();
}

struct SearchEnd {
  mbh::Result result;
  int signal = 0;        // the stop signal, 0 when none
  bool unwritten = false;  // results the archive did not take
  archive::RunStatus status = archive::RunStatus::finished;
};

// Runs the search and ends run `run_id`: an exception drains the queue, marks the run
// failed and is rethrown; otherwise the queue is drained (30 s after a signal, else up to
// 30 minutes for a busy or full archive) and the run marked interrupted, failed (results
// left unwritten) or finished.
inline SearchEnd run_search_to_end(const mbh::LocalSolve& solve, const mbh::Candidate& initial,
                                   const mbh::Options& mo, archive::Archive& archive, archive::SolutionQueue& queue,
                                   const search::ArchiveSink& sink, std::int64_t run_id) {
  SearchEnd end;
  try {
    end.result = mbh::run(solve, initial, mo);
  } catch (...) {
    queue.drain([] { return false; });
    try {
      archive.end_run(run_id, archive::RunStatus::failed);
    } catch (...) {
    }
    throw;
  }
  end.signal = stop_signal();
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(end.signal ? 30 : 1800);
  queue.drain([&] { return std::chrono::steady_clock::now() < until; });
  end.unwritten = queue.size() + sink.unqueued() > 0;
  end.status = end.signal ? archive::RunStatus::interrupted
                          : end.unwritten ? archive::RunStatus::failed : archive::RunStatus::finished;
  archive.end_run(run_id, end.status);
  return end;
}

// run_search's exit status (search.hpp) at the end of a search with `feasible` results.
inline int search_exit_code(const SearchEnd& end, int feasible) {
  if (end.signal) return 128 + end.signal;
  if (end.unwritten) return kExitArchiveUnwritable;
  return feasible > 0 ? 0 : 1;
}

}  // namespace spiral::tool
