// The registry of problem kinds (kinds.hpp).
#include "kinds.hpp"

#include "crtbp_cmd.hpp"
#include "manyrev_cmd.hpp"
#include "rendezvous_cmd.hpp"

#include <spiral/kinds/crtbp/solution.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/kinds/manyrev/state_table.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>
#include <spiral/kinds/rendezvous/state_table.hpp>

namespace spiral::tool {

const std::vector<ProblemKind>& problem_kinds() {
  static const std::vector<ProblemKind> kinds{
      {"rendezvous", "heliocentric rendezvous (thesis sec. 3.9), fixed or minimum time", run_solve_rendezvous, 1e-12,
       problems::is_rendezvous_solution, run_verify_rendezvous, problems::rendezvous_state_table},
      {"manyrev", "many-revolution geocentric transfer (thesis ch. 4)", run_solve_manyrev,
       1e-11,  // as in the thesis (Fig. 4.5)
       problems::is_manyrev_solution, run_verify_manyrev, problems::manyrev_state_table, run_search_manyrev},
      {"crtbp", "Earth-Moon circular restricted three-body transfer (thesis ch. 7)", run_solve_crtbp, 1e-12,
       problems::is_crtbp_solution, run_verify_crtbp, problems::crtbp_state_table, run_search_crtbp},
  };
  return kinds;
}

std::string describe_config(const problems::ConfigDocument& doc) {
  std::string out = doc.source;
  for (std::size_t i = 1; i < doc.chain.size(); ++i) out += (i == 1 ? " (extends " : ", ") + doc.chain[i];
  return doc.extends() ? out + ")" : out;
}

const ProblemKind& kind_of_config(const problems::ConfigDocument& doc) {
  std::string kind = problems::config_kind(doc);
  if (kind.empty()) kind = "rendezvous";  // its schema then names what is missing
  std::string known;
  for (const auto& k : problem_kinds()) {
    if (k.name == kind) return k;
    known += (known.empty() ? "" : ", ") + std::string(k.name);
  }
  const problems::ConfigReader root(doc);
  const auto p = root.optional_table("problem");
  const std::string written = p ? p->written("kind") : kind;
  if (kind == "search")
    throw problems::ConfigError("problem.kind", written, "a search config: run it with `spiral search`", doc.source);
  throw problems::ConfigError("problem.kind", written, "unknown problem kind (known: " + known + ")", doc.source);
}

const ProblemKind& kind_of_solution(const nlohmann::json& j) {
  for (const auto& k : problem_kinds())
    if (k.owns_solution(j)) return k;
  // Not one of ours: the rendezvous reader names the field and the value it expects.
  return problem_kinds().front();
}

}  // namespace spiral::tool
