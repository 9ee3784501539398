// Merging archives: the searches of a scheduler's job array (`spiral search --shard i/N`,
// one archive each) into one file, `spiral archive merge A.db B.db ... -o ALL.db`.
//
// Provenance: every run keeps its config text, seed, program version, start and end,
// status, host and pid; its notes gain "merged from FILE (run N)". Solutions keep every
// column (run, hop, times, counts of duplicates), their parent links remapped to the new
// ids.
//
// Deduplication: a run is the same run when its start time, host, pid, seed and config
// text agree. Merging it again (the same file twice, an archive into a copy of itself,
// yesterday's merge with today's archives) adds only its solutions that are not there:
// a solution is there when a row of that run has the same hop and agrees within
// DuplicateTolerance in both dates and the final mass. Distinct runs that found the
// same optimum keep a row each: they are separate findings.
//
// Every source is opened read-only and checked (a Spiral archive of a readable schema
// version) before the destination is opened or created; the destination may exist
// already (it is then added to). Each copied run or solution is one transaction: a merge
// killed midway leaves a consistent destination that the next merge completes.
#pragma once

#include "spiral/archive/archive.hpp"

#include <filesystem>
#include <string>
#include <vector>

namespace spiral::archive {

struct MergeSourceReport {
  std::filesystem::path path;
  std::size_t runs_copied = 0, runs_present = 0;
  std::size_t solutions_copied = 0, solutions_present = 0;
};

// ArchiveError: not_an_archive / incompatible_version / not_found for a source (before
// anything is written), usage when the destination is one of the sources, and any
// error of the writes.
std::vector<MergeSourceReport> merge_archives(const std::vector<std::filesystem::path>& sources,
                                              const std::filesystem::path& destination,
                                              const DuplicateTolerance& tol = {});

}  // namespace spiral::archive
