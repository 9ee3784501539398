// The messages between the islands of a distributed date search (`mpirun -np N spiral
// search`, tools/spiral/search.cpp), as JSON text over spiral::islands::Transport:
//
// - kStart, rank 0 -> each worker, once, when the archive is open and the run begun:
//   {"run_id", "resume": the solution JSON to resume from or null}. A worker starts
//   searching only then, so a bad archive never has islands search for nothing.
// - kRecord, worker -> 0: a verified feasible result, as its archive record, with the
//   (rank, hop) that found it and that of the incumbent it was perturbed from; rank 0
//   writes it (the only writer) and links the parent when that reached it first.
// - kHop, worker -> 0: one per hop, {"hop", "feasible", "log": the hop-log line or
//   null}: rank 0 counts every island's hops and writes the one hop log.
// - kMigrant, island -> island: a feasible incumbent (mbh::Options::emigrate), with its
//   trajectory as the fixed-date solution JSON; the receiver rebuilds the trajectory.
// - kStop, rank 0 -> each worker: stop starting hops (rank 0 was interrupted or failed).
#pragma once

#include <spiral/archive/archive.hpp>
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>
#include <spiral/mbh/mbh.hpp>
#include <spiral/search/hop.hpp>

#include <cstdint>
#include <string>

namespace spiral::search {

enum IslandTag : int { kStartTag = 1, kRecordTag = 2, kHopTag = 3, kMigrantTag = 4, kStopTag = 5 };

// A solve of a distributed search: the island (rank) and its hop. rank < 0: unknown.
struct Origin {
  int rank = -1;
  long long hop = -1;
  friend auto operator<=>(const Origin&, const Origin&) = default;
};
Origin origin_of(const HopPayload* p);

struct RecordMessage {
  archive::SolutionRecord record;  // run_id and id unset: rank 0 fills in the run
  Origin origin, parent;
};
std::string encode_record(const archive::SolutionRecord& r, Origin origin, Origin parent);
RecordMessage decode_record(const std::string& bytes);  // std::runtime_error on a malformed message

// The incumbent `r` (feasible, with a HopPayload) found by `origin`.
std::string encode_migrant(const mbh::LocalResult& r, const HopPayload& p, Origin origin);
// Back to a feasible result whose payload carries the trajectory rebuilt for `problem`
// and the origin. Throws on a malformed message or a solution that does not fit.
mbh::LocalResult decode_migrant(const std::string& bytes, const problems::VariableTimeRendezvousProblem& problem);

}  // namespace spiral::search
