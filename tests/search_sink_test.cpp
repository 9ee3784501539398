// The date search's archive sink (mbh/search, sink.hpp), in-process: which events become
// archive records, what a record holds, the parent link to the incumbent a start was
// perturbed from, and a full queue that waits for the archive instead of dropping.
#include <catch2/catch.hpp>

#include <sqlite3.h>

#include <chrono>
#include <memory>
#include <string>

#include "archive_fixtures.hpp"
#include "spiral/archive/archive.hpp"
#include "spiral/archive/queue.hpp"
#include "spiral/islands/transport.hpp"
#include "spiral/search/island_messages.hpp"
#include "spiral/search/sink.hpp"

#include <set>
#include <stdexcept>

namespace ar = spiral::archive;
namespace mbh = spiral::mbh;
namespace se = spiral::search;
using spiral_test::make_run;
using spiral_test::TempDir;

namespace {

std::shared_ptr<se::HopPayload> payload(bool feasible, double mass) {
  auto p = std::make_shared<se::HopPayload>();
  p->feasible = feasible;
  p->final_mass_kg = mass;
  p->t0_jd = 2454000.5;
  p->tf_jd = 2454300.5 + mass * 1e-3;  // distinct dates: never counted as duplicates
  p->tof_days = p->tf_jd - p->t0_jd;
  p->solution_json = R"({"format":"spiral-solution","final_mass_kg":)" + std::to_string(mass) + "}";
  return p;
}

mbh::Event event(mbh::EventKind kind, int hop, std::shared_ptr<const se::HopPayload> out, bool feasible,
                 std::shared_ptr<const se::HopPayload> start = nullptr) {
  mbh::Event e;
  e.kind = kind;
  e.hop = hop;
  e.result.feasible = feasible;
  e.result.objective = out ? -out->final_mass_kg / 1000.0 : 0.0;
  e.result.constraint_norm = 1e-9;
  e.result.iterations = 40 + hop;
  e.result.seconds = 0.25;
  e.result.payload = out;
  e.start.payload = start;
  return e;
}

}  // namespace

TEST_CASE("archive sink: feasible results become records linked to their parents", "[search][archive]") {
  TempDir dir;
  auto archive = ar::Archive::open(dir.path / "a.db", ar::OpenMode::create_new);
  const auto run = archive.begin_run(make_run());
  ar::SolutionQueue queue(archive, {});
  int waits = 0;
  se::ArchiveSink sink(queue, {run, "cauchy", [] { return false; }, [&] { ++waits; }});

  const auto first = payload(true, 700.0);
  const auto t0 = sink.accept(event(mbh::EventKind::Initial, 0, first, true), 1.5);
  REQUIRE(t0);
  CHECK(first->ticket == t0);

  // Not records: an infeasible result, a feasible DDP result the verification refused,
  // an abandoned solve, a status event.
  CHECK_FALSE(sink.accept(event(mbh::EventKind::HopResult, 1, payload(false, 710.0), false, first), 2.0));
  CHECK_FALSE(sink.accept(event(mbh::EventKind::HopResult, 2, payload(false, 720.0), true, first), 2.5));
  auto abandoned = event(mbh::EventKind::HopResult, 3, payload(true, 730.0), true, first);
  abandoned.result.iterations = -1;
  CHECK_FALSE(sink.accept(abandoned, 3.0));
  CHECK_FALSE(sink.accept(event(mbh::EventKind::Status, 4, payload(true, 740.0), true, first), 3.5));

  const auto second = payload(true, 750.0);
  auto hop5 = event(mbh::EventKind::HopResult, 5, second, true, first);
  hop5.time_hopped = true;
  const auto t5 = sink.accept(hop5, 4.0);
  REQUIRE(t5);
  auto restart = event(mbh::EventKind::HopResult, 6, payload(true, 745.0), true, nullptr);
  restart.restart = true;
  REQUIRE(sink.accept(restart, 5.0));

  CHECK(queue.flush() == 3);
  CHECK(sink.unqueued() == 0);
  CHECK(waits == 0);
  REQUIRE(archive.count() == 3);
  const auto r0 = archive.get(t0->id);
  const auto r5 = archive.get(t5->id);
  REQUIRE(r0);
  REQUIRE(r5);
  CHECK(r0->perturbation == "initial");
  CHECK(r0->hop == 0);
  CHECK(r0->wall_time_s == 1.5);
  CHECK(r0->final_mass_kg == 700.0);
  CHECK(r0->ddp_iterations == 40);
  CHECK_FALSE(r0->parent_id.has_value());
  CHECK(r5->perturbation == "cauchy");
  CHECK(r5->synodic_hop);
  CHECK(r5->hop == 5);
  CHECK(r5->t0_jd == second->t0_jd);
  CHECK(r5->tf_jd == second->tf_jd);
  CHECK(r5->objective == -0.75);
  CHECK(r5->solution_json == second->solution_json);
  REQUIRE(r5->parent_id.has_value());
  CHECK(*r5->parent_id == t0->id);  // the incumbent it was perturbed from
  int restarts = 0;
  for (const auto& r : archive.query()) restarts += r.perturbation == "restart";
  CHECK(restarts == 1);
}

TEST_CASE("archive sink: a full queue waits for the archive, and a stop counts what is left", "[search][archive]") {
  TempDir dir;
  ar::OpenOptions oo;
  oo.mode = ar::OpenMode::create_new;
  oo.busy_timeout = std::chrono::milliseconds(0);  // a locked archive refuses at once
  auto archive = ar::Archive::open(dir.path / "a.db", oo);
  const auto run = archive.begin_run(make_run());
  ar::SolutionQueue::Options qo;
  qo.capacity = 1;
  ar::SolutionQueue queue(archive, qo);
  int waits = 0;
  bool stop = false;
  se::ArchiveSink sink(queue, {run, "pareto", [&] { return stop; }, [&] { ++waits; }});
  REQUIRE(sink.accept(event(mbh::EventKind::Initial, 0, payload(true, 700.0), true), 1.0));
  // The queue holds one: the next result waits until the first is written.
  REQUIRE(sink.accept(event(mbh::EventKind::HopResult, 1, payload(true, 701.0), true), 2.0));
  CHECK(waits == 1);
  CHECK(archive.count() == 1);
  // Another connection holds the write lock, and a stop signal comes: the full queue
  // cannot take the next result, which is counted as unqueued, not silently lost.
  sqlite3* other = nullptr;
  REQUIRE(sqlite3_open((dir.path / "a.db").c_str(), &other) == SQLITE_OK);
  REQUIRE(sqlite3_exec(other, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr) == SQLITE_OK);
  stop = true;
  CHECK_FALSE(sink.accept(event(mbh::EventKind::HopResult, 2, payload(true, 702.0), true), 3.0));
  CHECK(sink.unqueued() == 1);
  CHECK(queue.size() == 1);
  REQUIRE(sqlite3_exec(other, "COMMIT", nullptr, nullptr, nullptr) == SQLITE_OK);
  sqlite3_close(other);
  CHECK(queue.flush(true) == 1);
  CHECK(archive.count() == 2);
}

TEST_CASE("islands: a record and a migrant survive the trip between ranks", "[search][islands]") {
  ar::SolutionRecord r;
  r.hop = 7;
  r.wall_time_s = 12.5;
  r.objective = -0.75;
  r.final_mass_kg = 750.25;
  r.t0_jd = 2454857.5;
  r.tf_jd = 2455455.5;
  r.tof_days = 598.0;
  r.constraint_norm = 3e-9;
  r.ddp_iterations = 120;
  r.solve_time_s = 0.4;
  r.perturbation = "pareto";
  r.synodic_hop = true;
  r.rank = 3;
  r.revolutions = 248.5;
  r.solution_json = R"({"a":[1,2,"\"q\""]})";
  const se::RecordMessage m = se::decode_record(se::encode_record(r, {3, 7}, {1, 4}));
  CHECK(m.record == r);  // run_id, id and created_at are rank 0's to set: unset on both sides
  CHECK(m.origin == se::Origin{3, 7});
  CHECK(m.parent == se::Origin{1, 4});
  CHECK(se::decode_record(se::encode_record(r, {3, 7}, {})).parent.rank == -1);
  CHECK_THROWS_AS(se::decode_record("{\"hop\": 1}"), std::runtime_error);
  CHECK_THROWS_AS(se::decode_record("not json"), std::runtime_error);
}

TEST_CASE("islands: without mpirun a search is one island of one rank", "[search][islands]") {
  spiral::islands::Transport t;
  CHECK(t.rank() == 0);
  CHECK(t.size() == 1);
  CHECK_FALSE(t.distributed());
  CHECK(t.poll().empty());
  CHECK(t.finish(nullptr, nullptr));
  CHECK(spiral::islands::island_seed(11, 0) == 11);
  std::set<std::uint64_t> seeds;
  for (int r = 0; r < 64; ++r) seeds.insert(spiral::islands::island_seed(11, r));
  CHECK(seeds.size() == 64);
  for (int i = 0; i < 64; ++i) CHECK(seeds.count(11 + static_cast<std::uint64_t>(i)) == (i == 0 ? 1u : 0u));
}
