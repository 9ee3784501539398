// The islands' messages (island_messages.hpp).
#include <spiral/search/island_messages.hpp>

#include <nlohmann/json.hpp>

#include <memory>
#include <stdexcept>

namespace spiral::search {

using json = nlohmann::json;

Origin origin_of(const HopPayload* p) {
  return p ? Origin{p->origin_rank, p->origin_hop} : Origin{};
}

namespace {
json origin_json(Origin o) { return o.rank < 0 ? json() : json::array({o.rank, o.hop}); }
Origin origin_from(const json& j) {
  if (j.is_null()) return {};
  return {j.at(0).get<int>(), j.at(1).get<long long>()};
}
}  // namespace

std::string encode_record(const archive::SolutionRecord& r, Origin origin, Origin parent) {
  json j = {{"hop", r.hop},
            {"wall_time_s", r.wall_time_s},
            {"objective", r.objective},
            {"final_mass_kg", r.final_mass_kg},
            {"t0_jd", r.t0_jd},
            {"tf_jd", r.tf_jd},
            {"tof_days", r.tof_days},
            {"constraint_norm", r.constraint_norm},
            {"ddp_iterations", r.ddp_iterations},
            {"solve_time_s", r.solve_time_s},
            {"perturbation", r.perturbation},
            {"synodic_hop", r.synodic_hop},
            {"rank", r.rank},
            {"revolutions", r.revolutions ? json(*r.revolutions) : json()},
            {"solution_json", r.solution_json},
            {"origin", origin_json(origin)},
            {"parent", origin_json(parent)}};
  return j.dump();
}

RecordMessage decode_record(const std::string& bytes) {
  try {
    const json j = json::parse(bytes);
    RecordMessage m;
    auto& r = m.record;
    r.hop = j.at("hop").get<std::int64_t>();
    r.wall_time_s = j.at("wall_time_s").get<double>();
    r.objective = j.at("objective").get<double>();
    r.final_mass_kg = j.at("final_mass_kg").get<double>();
    r.t0_jd = j.at("t0_jd").get<double>();
    r.tf_jd = j.at("tf_jd").get<double>();
    r.tof_days = j.at("tof_days").get<double>();
    r.constraint_norm = j.at("constraint_norm").get<double>();
    r.ddp_iterations = j.at("ddp_iterations").get<std::int64_t>();
    r.solve_time_s = j.at("solve_time_s").get<double>();
    r.perturbation = j.at("perturbation").get<std::string>();
    r.synodic_hop = j.at("synodic_hop").get<bool>();
    r.rank = j.at("rank").get<std::int64_t>();
    if (!j.at("revolutions").is_null()) r.revolutions = j.at("revolutions").get<double>();
    r.solution_json = j.at("solution_json").get<std::string>();
    m.origin = origin_from(j.at("origin"));
    m.parent = origin_from(j.at("parent"));
    return m;
  } catch (const json::exception& e) {
    throw std::runtime_error(std::string("malformed island record: ") + e.what());
  }
}

std::string encode_migrant(const mbh::LocalResult& r, const HopPayload& p, Origin origin) {
  json x = json::array();
  for (Eigen::Index i = 0; i < r.x.size(); ++i) x.push_back(r.x[i]);
  json j = {{"x", std::move(x)},
            {"objective", r.objective},
            {"constraint_norm", r.constraint_norm},
            {"iterations", r.iterations},
            {"final_mass_kg", p.final_mass_kg},
            {"t0_jd", p.t0_jd},
            {"tf_jd", p.tf_jd},
            {"tof_days", p.tof_days},
            {"solution_json", p.solution_json},
            {"origin", origin_json(origin)}};
  return j.dump();
}

mbh::LocalResult decode_migrant(const std::string& bytes, const problems::VariableTimeRendezvousProblem& problem) {
  json j;
  try {
    j = json::parse(bytes);
  } catch (const json::exception& e) {
    throw std::runtime_error(std::string("malformed island migrant: ") + e.what());
  }
  try {
    mbh::LocalResult r;
    const auto& x = j.at("x");
    r.x.resize(static_cast<Eigen::Index>(x.size()));
    for (std::size_t i = 0; i < x.size(); ++i) r.x[static_cast<Eigen::Index>(i)] = x[i].get<double>();
    r.objective = j.at("objective").get<double>();
    r.constraint_norm = j.at("constraint_norm").get<double>();
    r.iterations = j.at("iterations").get<int>();
    r.feasible = true;
    auto p = std::make_shared<HopPayload>();
    p->feasible = true;
    p->final_mass_kg = j.at("final_mass_kg").get<double>();
    p->t0_jd = j.at("t0_jd").get<double>();
    p->tf_jd = j.at("tf_jd").get<double>();
    p->tof_days = j.at("tof_days").get<double>();
    p->solution_json = j.at("solution_json").get<std::string>();
    const Origin o = origin_from(j.at("origin"));
    p->origin_rank = o.rank;
    p->origin_hop = o.hop;
    p->traj = trajectory_from_json(problem, json::parse(p->solution_json), "an island's incumbent",
                                   w_of_days(problem, r.x));
    r.payload = std::move(p);
    return r;
  } catch (const json::exception& e) {
    throw std::runtime_error(std::string("malformed island migrant: ") + e.what());
  }
}

}  // namespace spiral::search
