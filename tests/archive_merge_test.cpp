// Merging archives (archive/merge.hpp): provenance kept, runs deduplicated, nothing
// written when a source is refused.
#include "archive_fixtures.hpp"

#include "spiral/archive/merge.hpp"

#include <map>

namespace {

using namespace spiral_test;
namespace ar = spiral::archive;

// An archive at `p` with one run of `n` records, each the child of the one before.
std::int64_t fill(const fs::path& p, std::uint64_t seed, int n, std::vector<std::int64_t>* ids = nullptr) {
  ar::Archive a = ar::Archive::open(p, ar::OpenMode::open_or_create);
  RunInfo info = make_run("shard");
  info.seed = seed;
  const std::int64_t run = a.begin_run(info);
  std::optional<std::int64_t> parent;
  for (int i = 0; i < n; ++i) {
    SolutionRecord r = make_record(run, i);
    r.t0_jd += 100.0 * static_cast<double>(seed);  // distinct optima per seed
    r.tf_jd += 100.0 * static_cast<double>(seed);
    r.duplicates = i % 2;
    r.parent_id = parent;
    parent = a.insert_solution(r);
    if (ids) ids->push_back(*parent);
  }
  a.end_run(run, ar::RunStatus::finished);
  return run;
}

// Everything of a record except the ids the merge renumbers.
auto content(SolutionRecord r) {
  r.id = r.run_id = 0;
  r.parent_id.reset();
  return r;
}

}  // namespace

TEST_CASE("archive merge: runs and solutions keep their provenance, parents are remapped", "[archive][merge]") {
  TempDir t;
  const fs::path a = t.path / "a.db", b = t.path / "b.db", all = t.path / "all.db";
  fill(a, 1, 5);
  fill(b, 2, 3);
  const auto rep = ar::merge_archives({a, b}, all);
  REQUIRE(rep.size() == 2);
  CHECK(rep[0].runs_copied == 1);
  CHECK(rep[0].solutions_copied == 5);
  CHECK(rep[1].solutions_copied == 3);

  const ar::Archive out = ar::Archive::open(all, ar::OpenMode::read_only);
  CHECK(out.integrity_check());
  const auto runs = out.runs();
  REQUIRE(runs.size() == 2);
  const ar::Archive src_a = ar::Archive::open(a, ar::OpenMode::read_only);
  const RunInfo ra = src_a.runs().at(0);
  CHECK(runs[0].started_at == ra.started_at);
  CHECK(runs[0].ended_at == ra.ended_at);
  CHECK(runs[0].hostname == ra.hostname);
  CHECK(runs[0].pid == ra.pid);
  CHECK(runs[0].seed == 1);
  CHECK(runs[0].config_text == ra.config_text);
  CHECK(runs[0].status == ar::RunStatus::finished);
  CHECK(runs[0].notes.find("shard; merged from " + a.string() + " (run 1)") == 0);
  CHECK(runs[1].seed == 2);

  // Every solution as it was, in its run, its parent the copy of its parent.
  ar::Filter f;
  f.order = ar::Order::id;
  const auto merged = out.query(f);
  REQUIRE(merged.size() == 8);
  std::map<std::int64_t, const SolutionRecord*> by_id;
  for (const auto& r : merged) by_id[r.id] = &r;
  const auto from_a = src_a.query(f);
  for (std::size_t i = 0; i < from_a.size(); ++i) {
    CHECK(content(merged[i]) == content(from_a[i]));
    CHECK(merged[i].run_id == runs[0].id);
    REQUIRE(merged[i].parent_id.has_value() == from_a[i].parent_id.has_value());
    if (merged[i].parent_id) CHECK(by_id.at(*merged[i].parent_id)->hop == merged[i].hop - 1);
  }
  CHECK(merged[1].duplicates == 1);
}

TEST_CASE("archive merge: merging again adds only what is new", "[archive][merge]") {
  TempDir t;
  const fs::path a = t.path / "a.db", all = t.path / "all.db", later = t.path / "later.db";
  fill(a, 1, 4);
  ar::merge_archives({a}, all);
  // The same file again, and twice in one call: nothing new.
  const auto again = ar::merge_archives({a, a}, all);
  for (const auto& r : again) {
    CHECK(r.runs_copied == 0);
    CHECK(r.runs_present == 1);
    CHECK(r.solutions_copied == 0);
    CHECK(r.solutions_present == 4);
  }
  // A copy of the archive whose run went on: its two new solutions only.
  fs::copy_file(a, later);
  {
    ar::Archive w = ar::Archive::open(later, ar::OpenMode::open_existing);
    for (int i = 4; i < 6; ++i) {
      SolutionRecord r = make_record(1, i);
      r.t0_jd += 100.0;
      r.tf_jd += 100.0;
      w.insert_solution(r);
    }
  }
  const auto more = ar::merge_archives({later}, all);
  CHECK(more[0].solutions_copied == 2);
  CHECK(more[0].solutions_present == 4);
  const ar::Archive out = ar::Archive::open(all, ar::OpenMode::read_only);
  CHECK(out.runs().size() == 1);
  CHECK(out.count() == 6);
}

TEST_CASE("archive merge: a run still running in its source is interrupted in the copy", "[archive][merge]") {
  TempDir t;
  const fs::path a = t.path / "a.db", all = t.path / "all.db";
  fill(a, 1, 1);
  // As a copy taken while its search ran would have it.
  fs::copy_file(a, t.path / "running.db");
  raw_exec(t.path / "running.db", "UPDATE runs SET status = 'running', ended_at = NULL");
  ar::merge_archives({t.path / "running.db"}, all);
  const ar::Archive out = ar::Archive::open(all, ar::OpenMode::read_only);
  REQUIRE(out.runs().size() == 1);
  CHECK(out.runs()[0].status == ar::RunStatus::interrupted);
}

TEST_CASE("archive merge: a foreign file, another schema version or the destination as a source writes nothing",
          "[archive][merge]") {
  TempDir t;
  const fs::path a = t.path / "a.db", all = t.path / "all.db";
  fill(a, 1, 2);
  write_bytes(t.path / "notes.txt", "not an archive\n");
  auto e = error_of([&] { ar::merge_archives({a, t.path / "notes.txt"}, all); });
  REQUIRE(e);
  CHECK(e->kind() == ArchiveError::Kind::not_an_archive);
  CHECK_FALSE(fs::exists(all));

  fs::copy_file(a, t.path / "v99.db");
  raw_exec(t.path / "v99.db", "UPDATE meta SET value = '99' WHERE key = 'schema_version'");
  e = error_of([&] { ar::merge_archives({a, t.path / "v99.db"}, all); });
  REQUIRE(e);
  CHECK(e->kind() == ArchiveError::Kind::incompatible_version);
  CHECK_FALSE(fs::exists(all));

  e = error_of([&] { ar::merge_archives({a}, a); });
  REQUIRE(e);
  CHECK(e->kind() == ArchiveError::Kind::usage);
  const ar::Archive same = ar::Archive::open(a, ar::OpenMode::read_only);
  CHECK(same.runs().size() == 1);
  CHECK(same.count() == 2);
}
