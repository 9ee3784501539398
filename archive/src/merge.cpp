// Merging archives (merge.hpp).
#include "spiral/archive/merge.hpp"

#include <fmt/core.h>

#include <cmath>
#include <map>
#include <optional>
#include <system_error>

namespace spiral::archive {

namespace {

bool same_run(const RunInfo& a, const RunInfo& b) {
  return a.started_at == b.started_at && a.hostname == b.hostname && a.pid == b.pid && a.seed == b.seed &&
         a.config_text == b.config_text;
}

bool same_solution(const SolutionRecord& a, const SolutionRecord& b, const DuplicateTolerance& tol) {
  return a.hop == b.hop && std::abs(a.t0_jd - b.t0_jd) <= tol.date_days && std::abs(a.tf_jd - b.tf_jd) <= tol.date_days &&
         std::abs(a.final_mass_kg - b.final_mass_kg) <= tol.mass_kg;
}

}  // namespace

std::vector<MergeSourceReport> merge_archives(const std::vector<std::filesystem::path>& sources,
                                              const std::filesystem::path& destination,
                                              const DuplicateTolerance& tol) {
  // Every source first, read-only: a foreign file or another schema version is refused
  // before the destination is touched.
  std::vector<Archive> in;
  for (const auto& s : sources) {
    std::error_code ec;
    if (std::filesystem::exists(destination, ec) && std::filesystem::equivalent(s, destination, ec))
      throw ArchiveError(ArchiveError::Kind::usage,
                         fmt::format("'{}' is both a source and the destination", destination.string()));
    in.push_back(Archive::open(s, OpenMode::read_only));
  }
  OpenOptions oo;
  oo.mode = OpenMode::open_or_create;
  oo.durability = Durability::process_crash;  // a killed merge is simply run again
  Archive out = Archive::open(destination, oo);

  std::vector<MergeSourceReport> report;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const Archive& src = in[i];
    MergeSourceReport rep;
    rep.path = sources[i];
    std::map<std::int64_t, std::int64_t> new_id;  // source solution id -> destination id
    for (const RunInfo& run : src.runs()) {
      std::optional<std::int64_t> dest_run;
      for (const RunInfo& d : out.runs())
        if (same_run(run, d)) dest_run = d.id;
      std::vector<SolutionRecord> present;
      if (dest_run) {
        ++rep.runs_present;
        Filter f;
        f.run_id = *dest_run;
        f.with_solution_json = false;
        present = out.query(f);
      } else {
        RunInfo copy = run;
        copy.notes += fmt::format("{}merged from {} (run {})", copy.notes.empty() ? "" : "; ", sources[i].string(),
                                  run.id);
        dest_run = out.import_run(copy);
        ++rep.runs_copied;
      }
      Filter f;
      f.run_id = run.id;
      f.order = Order::id;  // parents before their children
      f.with_solution_json = false;
      for (const SolutionRecord& head : src.query(f)) {
        const SolutionRecord* match = nullptr;
        for (const auto& p : present)
          if (same_solution(head, p, tol)) match = &p;
        if (match) {
          new_id[head.id] = match->id;
          ++rep.solutions_present;
          continue;
        }
        SolutionRecord r = *src.get(head.id);  // with its solution JSON, one at a time
        const std::int64_t old_id = r.id;
        r.id = 0;
        r.run_id = *dest_run;
        if (r.parent_id) {
          const auto it = new_id.find(*r.parent_id);
          r.parent_id = it != new_id.end() ? std::optional<std::int64_t>(it->second) : std::nullopt;
        }
        new_id[old_id] = out.insert_solution(r);
        ++rep.solutions_copied;
      }
    }
    report.push_back(rep);
  }
  return report;
}

}  // namespace spiral::archive
