// Tests of archive::SolutionQueue: results wait, in order and complete, while
// another connection holds the archive's write lock or the archive is full,
// and are written once it can be written; parents are resolved through
// tickets; the queue is bounded and gives up only after its limit.
#include <catch2/catch.hpp>

#include <sqlite3.h>

#include <chrono>
#include <thread>

#include "archive_fixtures.hpp"
#include "spiral/archive/queue.hpp"

namespace fs = std::filesystem;
using namespace spiral::archive;
using spiral_test::make_record;
using spiral_test::make_run;
using spiral_test::LockHolder;
using spiral_test::TempDir;
using namespace std::chrono_literals;

namespace {

SolutionQueue::Options quick_options() {
  SolutionQueue::Options o;
  o.capacity = 4;
  o.first_retry = 200ms;  // long enough that a loaded machine does not reach it by accident
  o.max_retry = 400ms;
  o.give_up_after = 10s;
  return o;
}

Archive open_quick(const fs::path& p) {
  OpenOptions oo;
  oo.busy_timeout = 20ms;
  return Archive::open(p, oo);
}

}  // namespace

TEST_CASE("queue: results wait while another client holds the lock, then land in order", "[archive][queue]") {
  TempDir dir;
  const auto path = dir.path / "busy.db";
  auto a = open_quick(path);
  const auto run = a.begin_run(make_run());
  SolutionQueue q(a, quick_options());

  LockHolder lock(path);
  const auto t0 = q.push(make_record(run, 0));
  const auto t1 = q.push(make_record(run, 1), t0);  // parent: the first, not yet written
  const auto t2 = q.push(make_record(run, 2), t1);
  REQUIRE(t0);
  CHECK(q.flush() == 0);
  CHECK(q.state() == QueueState::busy);
  CHECK(q.size() == 3);
  CHECK(t0->id == 0);
  CHECK(q.flush() == 0);  // within the backoff: not even tried
  CHECK(q.refusals() == 1);
  std::this_thread::sleep_for(250ms);  // longer than the busy timeout and the backoff: still refused
  CHECK(q.flush() == 0);
  CHECK(q.refusals() == 2);
  CHECK_FALSE(q.gave_up());
  CHECK(q.last_refusal().find("locked") != std::string::npos);

  lock.release();
  CHECK(q.drain([] { return true; }));
  CHECK(q.state() == QueueState::writing);
  CHECK(q.written() == 3);
  CHECK(a.count() == 3);
  CHECK(a.get(t1->id)->parent_id == t0->id);
  CHECK(a.get(t2->id)->parent_id == t1->id);
  Filter f;
  f.order = Order::id;
  const auto rows = a.query(f);
  REQUIRE(rows.size() == 3);
  for (int i = 0; i < 3; ++i) CHECK(rows[static_cast<std::size_t>(i)].hop == i);
}

TEST_CASE("queue: a full archive keeps the queue, which is written once space returns", "[archive][queue]") {
  TempDir dir;
  auto a = open_quick(dir.path / "full.db");
  const auto run = a.begin_run(make_run());
  SolutionQueue q(a, quick_options());
  a.set_size_limit(a.size_bytes());
  std::vector<std::shared_ptr<const Ticket>> tickets;
  for (int i = 0; i < 3; ++i) {
    auto r = make_record(run, i);
    r.solution_json = nlohmann::json{{"blob", std::string(50'000, 'a' + static_cast<char>(i))}}.dump();
    tickets.push_back(q.push(r));
  }
  CHECK(q.flush() == 0);
  CHECK(q.state() == QueueState::full);
  CHECK(q.size() == 3);
  CHECK(a.count() == 0);
  CHECK(a.integrity_check());

  // Bounded: the fifth record is refused, the four kept.
  CHECK(q.push(make_record(run, 3)));
  CHECK_FALSE(q.push(make_record(run, 4)));
  CHECK(q.size() == q.capacity());

  a.set_size_limit(std::nullopt);
  CHECK(q.flush(true) == 4);
  CHECK(q.empty());
  CHECK(a.count() == 4);
  for (std::size_t i = 0; i < 3; ++i) CHECK(a.get(tickets[i]->id)->solution_json.size() > 50'000);
  CHECK(a.integrity_check());
}

TEST_CASE("queue: gives up only after its limit, keeping what it holds", "[archive][queue]") {
  TempDir dir;
  const auto path = dir.path / "stuck.db";
  auto a = open_quick(path);
  const auto run = a.begin_run(make_run());
  auto o = quick_options();
  o.give_up_after = 150ms;
  SolutionQueue q(a, o);
  LockHolder lock(path);
  q.push(make_record(run, 0));
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(q.drain([] { return true; }));
  CHECK(q.gave_up());
  CHECK(std::chrono::steady_clock::now() - t0 >= 150ms);
  CHECK(q.size() == 1);
  lock.release();
  CHECK(q.flush(true) == 1);  // a later success still writes it
  CHECK_FALSE(q.gave_up());
}

TEST_CASE("queue: duplicates are counted in the first row and resolve tickets to it", "[archive][queue]") {
  TempDir dir;
  auto a = open_quick(dir.path / "dup.db");
  const auto run = a.begin_run(make_run());
  SolutionQueue q(a, quick_options());
  const auto first = q.push(make_record(run, 0));
  auto again = make_record(run, 1);
  again.t0_jd = make_record(run, 0).t0_jd;
  again.tf_jd = make_record(run, 0).tf_jd;
  again.final_mass_kg = make_record(run, 0).final_mass_kg;
  const auto second = q.push(again, first);
  q.flush();
  CHECK(q.written() == 1);
  CHECK(q.duplicates() == 1);
  CHECK(second->id == first->id);
  CHECK(a.get(first->id)->duplicates == 1);
}
