// The date search's archive sink (sink.hpp).
#include <spiral/search/sink.hpp>

namespace spiral::search {

archive::SolutionRecord solution_record(const mbh::Event& e, const HopPayload& out, std::int64_t run_id,
                                        double wall_time_s, const std::string& perturbation) {
  archive::SolutionRecord rec;
  rec.run_id = run_id;
  rec.hop = e.hop;
  rec.wall_time_s = wall_time_s;
  rec.objective = e.result.objective;
  rec.final_mass_kg = out.final_mass_kg;
  rec.t0_jd = out.t0_jd;
  rec.tf_jd = out.tf_jd;
  rec.tof_days = out.tof_days;
  rec.constraint_norm = e.result.constraint_norm;
  rec.ddp_iterations = e.result.iterations;
  rec.solve_time_s = e.result.seconds;
  rec.perturbation = e.kind == mbh::EventKind::Initial ? "initial" : e.restart ? "restart" : perturbation;
  rec.synodic_hop = e.time_hopped;
  rec.solution_json = out.solution_json;
  return rec;
}

ArchiveSink::ArchiveSink(archive::SolutionQueue& queue, Options options)
    : queue_(queue), options_(std::move(options)) {}

std::shared_ptr<const archive::Ticket> ArchiveSink::accept(const mbh::Event& e, double wall_time_s) {
  if (e.kind != mbh::EventKind::Initial && e.kind != mbh::EventKind::HopResult) return nullptr;
  if (e.result.iterations == -1) return nullptr;  // abandoned for a stop signal: not a result
  const HopPayload* out = payload_of(e.result);
  if (!e.result.feasible || !out || !out->feasible) return nullptr;
  const archive::SolutionRecord rec = solution_record(e, *out, options_.run_id, wall_time_s, options_.perturbation);
  // The incumbent this start was perturbed from (for hop 0 of a resumed run: the
  // solution resumed from); its id is known by the time this record is written.
  std::shared_ptr<const archive::Ticket> parent;
  if (const HopPayload* from = payload_of(e.start)) parent = from->ticket;
  auto ticket = push(rec, std::move(parent));
  if (ticket) out->ticket = ticket;
  return ticket;
}

std::shared_ptr<const archive::Ticket> ArchiveSink::push(const archive::SolutionRecord& rec,
                                                         std::shared_ptr<const archive::Ticket> parent) {
  const auto stopped = [&] { return options_.stop && options_.stop(); };
  auto ticket = queue_.push(rec, parent);
  while (!ticket) {
    // The queue is full: wait for the archive rather than drop a result.
    queue_.drain([&] { return queue_.size() >= queue_.capacity() && !stopped(); });
    if (options_.on_wait) options_.on_wait();
    if (queue_.size() >= queue_.capacity()) break;  // gave up, or a stop signal
    ticket = queue_.push(rec, parent);
  }
  if (!ticket) ++unqueued_;
  return ticket;
}

}  // namespace spiral::search
