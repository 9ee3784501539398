// `spiral archive best|list|show ID|export ID [-o FILE]`: read-only queries of a
// search archive. The archive is opened read-only, so a missing file or a file that
// is not a Spiral archive is refused (exit 2) and never modified.
#include "search.hpp"

#include <spiral/archive/archive.hpp>
#include <spiral/archive/merge.hpp>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

namespace spiral::tool {
namespace {

namespace ar = spiral::archive;
namespace sp = spiral::problems;
using json = nlohmann::json;

// Every bound finite and in range: bad filters are input errors (exit 2).
void check_filters(const ArchiveArgs& a) {
  auto check = [](const char* name, const std::optional<double>& v) {
    if (v && !(std::isfinite(*v) && *v >= 0.0))
      throw ToolBadInput(fmt::format("{} = {}: must be a finite number >= 0", name, *v));
  };
  check("--tof-min", a.tof_min);
  check("--tof-max", a.tof_max);
  check("--min-mass", a.min_mass);
  if (a.limit && *a.limit < 1) throw ToolBadInput(fmt::format("--limit = {}: must be at least 1", *a.limit));
  if (a.run && *a.run < 1) throw ToolBadInput(fmt::format("--run = {}: run ids start at 1", *a.run));
}

// -o FILE must go into an existing directory (checked before anything is read or written).
void check_output_dir(const std::string& output) {
  const std::filesystem::path dir = std::filesystem::absolute(output).parent_path();
  if (!std::filesystem::is_directory(dir))
    throw ToolBadInput(fmt::format("-o = {}: directory {} does not exist", output, dir.string()));
}

ar::Filter make_filter(const ArchiveArgs& a) {
  check_filters(a);
  ar::Filter f;
  f.run_id = a.run;
  if (!a.departure_from.empty()) f.t0_jd.min = sp::parse_epoch(a.departure_from, "TDB").jd();
  if (!a.departure_to.empty()) f.t0_jd.max = sp::parse_epoch(a.departure_to, "TDB").jd();
  if (a.tof_min && a.tof_max && *a.tof_min > *a.tof_max)
    throw ToolBadInput(fmt::format("--tof-min = {} exceeds --tof-max = {}", *a.tof_min, *a.tof_max));
  f.tof_days.min = a.tof_min;
  f.tof_days.max = a.tof_max;
  f.min_mass_kg = a.min_mass;
  if (a.limit) f.limit = static_cast<std::size_t>(*a.limit);
  f.order = ar::Order::objective;
  return f;
}

}  // namespace

// `spiral archive merge`: every source checked read-only first (archive/merge.hpp).
int run_merge(const ArchiveArgs& a) {
  std::vector<std::filesystem::path> sources;
  for (const auto& s : a.sources) {
    std::error_code ec;
    if (!std::filesystem::exists(s, ec)) throw ToolBadInput(fmt::format("archive merge: {}: no such file", s));
    if (std::filesystem::path(s) == std::filesystem::path(a.output) ||
        (std::filesystem::exists(a.output, ec) && std::filesystem::equivalent(s, a.output, ec)))
      throw ToolBadInput(fmt::format("--output = {}: is also a source", a.output));
    sources.emplace_back(s);
  }
  const auto report = ar::merge_archives(sources, a.output);
  std::size_t copied = 0;
  for (const auto& r : report) {
    fmt::print("{}: {} run(s) copied, {} already there; {} solution(s) copied, {} already there\n", r.path.string(),
               r.runs_copied, r.runs_present, r.solutions_copied, r.solutions_present);
    copied += r.solutions_copied;
  }
  const ar::Archive out = ar::Archive::open(a.output, ar::OpenMode::read_only);
  fmt::print("{}: {} run(s), {} solution(s) ({} new)\n", a.output, out.runs().size(), out.count(), copied);
  return 0;
}

// `spiral archive pareto`: the non-dominated optima in (final mass up, time of flight
// down) among those matching the filters, shortest flight first: every archived optimum
// such that no other has at least its final mass in at most its time of flight with one
// of the two strictly better. For a search over the number of revolutions this is the
// fuel against time-of-flight front (thesis sec. 5.3.3, Fig. 5.7). With -o FILE also a
// JSON array of the front (id, run, rank, revolutions, propellant, final mass, time of
// flight, dates).
int run_pareto(const ar::Archive& archive, const ArchiveArgs& a) {
  ar::Filter f = make_filter(a);
  f.with_solution_json = false;
  f.limit.reset();
  f.order = ar::Order::tof;
  std::vector<ar::SolutionRecord> all = archive.query(f);
  if (all.empty()) {
    fmt::print("no matching solutions in {} ({} in all)\n", a.archive, archive.count());
    return 1;
  }
  // Shortest flight first, heaviest first among equal flights: a point is on the front
  // when it is heavier than every point before it.
  std::stable_sort(all.begin(), all.end(), [](const ar::SolutionRecord& x, const ar::SolutionRecord& y) {
    return x.tof_days != y.tof_days ? x.tof_days < y.tof_days : x.final_mass_kg > y.final_mass_kg;
  });
  std::vector<ar::SolutionRecord> front;
  for (const auto& r : all)
    if (front.empty() || r.final_mass_kg > front.back().final_mass_kg) front.push_back(r);
  if (a.limit && front.size() > static_cast<std::size_t>(*a.limit)) front.resize(static_cast<std::size_t>(*a.limit));
  json out = json::array();
  fmt::print("{:>6} {:>4} {:>4} {:>8} {:>12} {:>12} {:>10}\n", "id", "run", "rank", "N_rev", "prop. (kg)",
             "m_f (kg)", "t_f (d)");
  for (const auto& r : front) {
    // The propellant from the solution (its initial mass); null where it has none.
    std::optional<double> prop;
    if (const auto full = archive.get(r.id)) {
      const json j = json::parse(full->solution_json, nullptr, false);
      if (j.is_object() && j.contains("propellant_kg") && j["propellant_kg"].is_number())
        prop = j["propellant_kg"].get<double>();
    }
    fmt::print("{:>6} {:>4} {:>4} {:>8} {:>12} {:>12.4f} {:>10.4f}\n", r.id, r.run_id, r.rank,
               r.revolutions ? fmt::format("{:.2f}", *r.revolutions) : "-",
               prop ? fmt::format("{:.4f}", *prop) : "-", r.final_mass_kg, r.tof_days);
    out.push_back({{"id", r.id},
                   {"run_id", r.run_id},
                   {"rank", r.rank},
                   {"revolutions", r.revolutions ? json(*r.revolutions) : json()},
                   {"propellant_kg", prop ? json(*prop) : json()},
                   {"final_mass_kg", r.final_mass_kg},
                   {"tof_days", r.tof_days},
                   {"t0_jd", r.t0_jd},
                   {"tf_jd", r.tf_jd}});
  }
  fmt::print("{} non-dominated of {} matching solution(s) (final mass against time of flight)\n", front.size(),
             all.size());
  if (!a.output.empty()) sp::write_json_file(a.output, out);  // its directory checked by run_archive
  return 0;
}

int run_archive(const ArchiveArgs& a) {
  if (a.action == "merge") return run_merge(a);
  std::error_code ec;
  if (!std::filesystem::exists(a.archive, ec))
    throw ToolBadInput(fmt::format("--archive = {}: no such file", a.archive));
  if (a.action == "best" || a.action == "list" || a.action == "pareto") check_filters(a);
  if (a.action == "pareto" && !a.output.empty()) check_output_dir(a.output);
  // Read-only: no -wal or -shm is created, and a read-only directory is fine.
  const ar::Archive archive = ar::Archive::open(a.archive, ar::OpenMode::read_only);
  if (a.action == "pareto") return run_pareto(archive, a);

  if (a.action == "best" || a.action == "list") {
    ar::Filter f = make_filter(a);
    std::vector<ar::SolutionRecord> recs;
    f.with_solution_json = false;
    if (a.action == "best") {
      if (auto b = archive.best(f)) recs.push_back(*b);
    } else {
      recs = archive.query(f);
    }
    if (recs.empty()) {
      fmt::print("no matching solutions in {} ({} in all)\n", a.archive, archive.count());
      return 1;
    }
    std::cout << ar::format_table(recs);
    if (a.action == "list") fmt::print("{} of {} matching solution(s)\n", recs.size(), archive.count(f));
    return 0;
  }

  const auto rec = archive.get(a.id);
  if (!rec) throw ToolBadInput(fmt::format("archive {}: no solution with id {}", a.archive, a.id));
  if (a.action == "show") {
    std::cout << ar::format_table({*rec});
    fmt::print("objective {:.10g}, ||psi|| {:.3e}, {} DDP iterations in {:.3f} s\n", rec->objective,
               rec->constraint_norm, rec->ddp_iterations, rec->solve_time_s);
    fmt::print("departure JD {:.6f} TDB, arrival JD {:.6f} TDB, perturbation '{}'{}, parent {}\n", rec->t0_jd,
               rec->tf_jd, rec->perturbation, rec->synodic_hop ? " with synodic hop" : "",
               rec->parent_id ? std::to_string(*rec->parent_id) : std::string("none"));
    if (const auto run = archive.get_run(rec->run_id))
      fmt::print("run {}: seed {}, version {}, {} on {} (pid {}), started {}, ended {}{}\n", run->id, run->seed,
                 run->program_version, ar::to_string(run->status), run->hostname, run->pid, run->started_at,
                 run->ended_at.value_or("-"), run->notes.empty() ? "" : ", " + run->notes);
    fmt::print("created {}{}\n", rec->created_at,
               rec->duplicates ? fmt::format("; found {} more time(s) by its run (near-identical optima)", rec->duplicates)
                               : "");
    return 0;
  }
  // export: the solution JSON that `spiral verify` and `spiral solve --initial-guess` take.
  json j = json::parse(rec->solution_json);
  // Searches store the config text once, with the run: the file gets it back.
  if (!j.contains("config"))
    if (const auto run = archive.get_run(rec->run_id)) j["config"] = run->config_text;
  if (a.output.empty()) {
    std::cout << j.dump(2) << "\n";
  } else {
    check_output_dir(a.output);
    sp::write_json_file(a.output, j);
    fmt::print("solution {} ({:.3f} kg) -> {}\n", rec->id, rec->final_mass_kg, a.output);
  }
  return 0;
}

}  // namespace spiral::tool
