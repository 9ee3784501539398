// Benchmark: how many verified solutions per second one archive writer takes (issue
// "MPI islands", item 7: rank 0's write capacity). A fake solver that returns at once:
// each record is a real archived Earth-Mars solution (its JSON, about 25 KB at 40
// stages) with its dates moved so that no two are duplicates, pushed through the
// search's own path (SolutionQueue::push + flush into Archive::insert_or_count, one WAL
// transaction each). Prints solutions/s for both durabilities: power_loss (fsync per
// commit, the search's default) and process_crash.
//   bench_archive [SOLUTION.json ("" for the default)] [COUNT=2000] [DIR=/tmp]
// Under mpirun (mpirun -np N bench_archive ...) it measures rank 0 of a distributed
// search instead: ranks 1..N-1 send COUNT records each as fast as they can, encoded as
// the islands send them (spiral::search::encode_record over islands::Transport), and
// rank 0 receives, decodes and writes them through the search's queue with the default
// durability; it prints the solutions/s rank 0 took.
// SOLUTION.json: any solution file; the default solves configs/earth_mars_2007.toml.
#include <spiral/archive/archive.hpp>
#include <spiral/archive/queue.hpp>
#include <spiral/islands/transport.hpp>
#include <spiral/search/island_messages.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/io/json.hpp>
#include <spiral/kinds/rendezvous/config.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

namespace ar = spiral::archive;
namespace sp = spiral::problems;

namespace {

std::string solution_text(int argc, char** argv) {
  if (argc > 1 && *argv[1]) return sp::read_json_file(argv[1]).dump();  // "" : the default
  const auto cfg = sp::load_rendezvous_config(std::string(SPIRAL_SOURCE_DIR_BENCH) + "/configs/earth_mars_2007.toml");
  const sp::RendezvousProblem p(sp::make_rendezvous_spec(cfg));
  std::vector<spiral::ddp::VectorXd> u{spiral::ddp::VectorXd::Zero(3)}, w{spiral::ddp::VectorXd::Zero(0)};
  spiral::ddp::Trajectory t = spiral::ddp::make_trajectory(p, u, w);
  const auto sum = spiral::ddp::Solver(p, cfg.solver).solve(t);
  return sp::solution_to_json(p, t[0], sum, "").dump();
}

// Solution i of a run: a real solution JSON, dates moved so that no two are duplicates.
ar::SolutionRecord fake_record(int i, const std::string& json) {
  ar::SolutionRecord r;
  r.hop = i;
  r.final_mass_kg = 750.0 + 1e-3 * i;
  r.objective = -r.final_mass_kg;
  r.t0_jd = 2454101.5 + 0.01 * i;  // 0.01 day apart: beyond the 0.001-day duplicate tolerance
  r.tof_days = 500.0;
  r.tf_jd = r.t0_jd + r.tof_days;
  r.constraint_norm = 1e-9;
  r.perturbation = "pareto";
  r.solution_json = json;
  return r;
}

double run(const std::filesystem::path& path, ar::Durability d, const std::string& json, int count) {
  std::filesystem::remove(path);
  ar::OpenOptions oo;
  oo.durability = d;
  ar::Archive a = ar::Archive::open(path, oo);
  ar::RunInfo info;
  info.config_text = "bench_archive";
  info.program_version = "bench";
  const auto run_id = a.begin_run(info);
  ar::SolutionQueue q(a, {});
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < count; ++i) {
    ar::SolutionRecord r = fake_record(i, json);
    r.run_id = run_id;
    q.push(std::move(r));
    q.flush();
  }
  q.drain([] { return true; });
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  a.end_run(run_id, ar::RunStatus::finished);
  return count / s;
}

// Rank 0 of a distributed search with workers whose solver returns at once.
int islands_main(spiral::islands::Transport& t, const std::string& json, int count, const std::filesystem::path& dir) {
  namespace se = spiral::search;
  if (t.rank() > 0) {
    for (int i = 0; i < count; ++i) {
      ar::SolutionRecord r = fake_record(i, json);
      r.t0_jd += 100.0 * t.rank();  // no two ranks' records are duplicates
      r.rank = t.rank();
      t.send(0, se::kRecordTag, se::encode_record(r, {t.rank(), i}, {}));
    }
    t.finish(nullptr, nullptr);
    t.finalize();
    return 0;
  }
  const auto path = dir / ("bench_archive_islands_" + std::to_string(::getpid()) + ".db");
  std::filesystem::remove(path);
  {
    ar::Archive a = ar::Archive::open(path);
    ar::RunInfo info;
    info.config_text = "bench_archive";
    info.program_version = "bench";
    const auto run_id = a.begin_run(info);
    ar::SolutionQueue q(a, {});
    const auto t0 = std::chrono::steady_clock::now();
    std::size_t got = 0;
    t.finish(
        [&](spiral::islands::Message&& m) {
          se::RecordMessage rm = se::decode_record(m.bytes);
          rm.record.run_id = run_id;
          q.push(std::move(rm.record));
          q.flush();
          ++got;
        },
        nullptr);
    q.drain([] { return true; });
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    a.end_run(run_id, ar::RunStatus::finished);
    std::printf("rank 0 of %d: %zu records from %d workers received, decoded and written (fsync per commit) in "
                "%.2f s: %.0f solutions/s (%lld in the archive)\n",
                t.size(), got, t.size() - 1, s, got / s, static_cast<long long>(a.count()));
  }
  std::filesystem::remove(path);
  for (const char* ext : {"-wal", "-shm"}) std::filesystem::remove(path.string() + ext);
  t.finalize();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  spiral::islands::Transport transport;
  const std::string json = solution_text(argc, argv);
  const int count = argc > 2 ? std::atoi(argv[2]) : 2000;
  const std::filesystem::path dir = argc > 3 ? argv[3] : "/tmp";
  if (transport.distributed()) return islands_main(transport, json, count, dir);
  const auto path = dir / ("bench_archive_" + std::to_string(::getpid()) + ".db");
  std::printf("solution JSON %zu bytes, %d solutions per run, archive in %s\n", json.size(), count, dir.c_str());
  const double full = run(path, ar::Durability::power_loss, json, count);
  std::printf("durability power_loss (fsync per commit, the search's default): %.0f solutions/s\n", full);
  const double normal = run(path, ar::Durability::process_crash, json, count);
  std::printf("durability process_crash: %.0f solutions/s\n", normal);
  std::filesystem::remove(path);
  for (const char* ext : {"-wal", "-shm"}) std::filesystem::remove(path.string() + ext);
  return 0;
}
