// Rendezvous solution files and their verification (kinds/rendezvous/solution.hpp).
#include <spiral/kinds/rendezvous/solution.hpp>

#include <limits>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/kinds/rendezvous/guess.hpp>
#include <spiral/dynamics/rk8.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace spiral::problems {

using nlohmann::json;
using solution_io::field;
using solution_io::state6;

namespace {
json vec(const Eigen::Ref<const Eigen::VectorXd>& v) { return solution_io::number_array(v); }
}  // namespace

json solution_to_json(const RendezvousProblem& p, const ddp::PhaseTrajectory& t, const ddp::Summary& sum,
                      const std::string& config_text) {
  const auto& s = p.spec();
  const auto& u = p.units();
  json j;
  j["format"] = "spiral-solution";
  j["format_version"] = 1;
  j["problem"] = {{"kind", "rendezvous"}, {"departure_body", s.departure_body}, {"arrival_body", s.arrival_body}};
  j["frame"] = "heliocentric, ecliptic and mean equinox of J2000";
  j["units"] = {{"position", "km"}, {"velocity", "km/s"}, {"mass", "kg"}, {"thrust", "N"},
                {"isp", "s"}, {"angles", "rad"}, {"time_scale", "TDB"}};
  j["constants"] = {{"mu_sun_km3s2", s.mu_sun_km3s2}, {"g0_m_s2", kG0_m_s2}, {"au_km", kAU_km}, {"day_s", kDay_s}};
  j["spacecraft"] = {{"mass_kg", s.mass_kg}, {"thrust_n", s.thrust_n}, {"isp_s", s.isp_s}};
  j["control_model"] = "throttle u in [0,1], yaw alpha and pitch beta in the RSW frame (thesis eq. 2.10-2.11), "
                       "constant over each stage";
  j["departure"] = {{"epoch_jd_tdb", s.departure.jd()}, {"epoch", format_epoch_tdb(s.departure)},
                    {"state_km", vec(s.departure_state_km)}};
  const Epoch arr = s.departure.plus_days(s.tof_days);
  j["arrival"] = {{"epoch_jd_tdb", arr.jd()}, {"epoch", format_epoch_tdb(arr)}, {"target_state_km", vec(s.arrival_state_km)}};
  j["tof_days"] = s.tof_days;
  j["stages"] = s.stages;
  j["steps_per_stage"] = s.steps_per_stage;
  json st = json::array();
  const double h_days = s.tof_days / s.stages;
  for (int k = 0; k <= s.stages; ++k) {
    const Epoch e = s.departure.plus_days(k * h_days);
    json row = {{"k", k},
                {"t_days", k * h_days},
                {"epoch_jd_tdb", e.jd()},
                {"epoch", format_epoch_tdb(e)},
                {"r_km", {u.length_km(t.x(0, k)), u.length_km(t.x(1, k)), u.length_km(t.x(2, k))}},
                {"v_kms", {u.speed_km_s(t.x(3, k)), u.speed_km_s(t.x(4, k)), u.speed_km_s(t.x(5, k))}},
                {"mass_kg", t.x(6, k) * s.mass_kg}};
    if (k < s.stages) {
      row["throttle"] = t.u(0, k);
      row["yaw_rad"] = t.u(1, k);
      row["pitch_rad"] = t.u(2, k);
    }
    st.push_back(row);
  }
  j["trajectory"] = st;
  const int N = s.stages;
  j["final_mass_kg"] = t.x(6, N) * s.mass_kg;
  Eigen::Matrix<double, 6, 1> psi = t.x.col(N).head(6) - p.arrival_nd();
  j["constraint_norm"] = psi.norm();
  j["constraint_norm_units"] = "nondimensional (DU = 1 AU, VU = AU/TU, TU = sqrt(AU^3/mu_sun))";
  j["miss_position_km"] = u.length_km(psi.head(3).norm());
  j["miss_velocity_kms"] = u.speed_km_s(psi.tail(3).norm());
  // Angle swept about the departure orbit's angular momentum, stage to stage.
  j["revolutions"] = trajectory_revolutions(p, t.x);
  j["multipliers"] = vec(t.lambda);
  j["summary"] = summary_to_json(sum);
  j["config"] = config_text;
  return j;
}

bool is_rendezvous_solution(const json& j) {
  return j.is_object() && j.contains("format") && j["format"] == "spiral-solution";
}

RendezvousSpec spec_from_json(const json& j, const std::string& src) {
  if (!is_rendezvous_solution(j))
    throw SolutionError(src + ": not a Spiral solution file (field 'format' must be \"spiral-solution\")");
  RendezvousSpec s;
  const json sc = field<json>(j, "spacecraft", src);
  s.mass_kg = field<double>(sc, "mass_kg", src);
  s.thrust_n = field<double>(sc, "thrust_n", src);
  s.isp_s = field<double>(sc, "isp_s", src);
  s.mu_sun_km3s2 = field<double>(field<json>(j, "constants", src), "mu_sun_km3s2", src);
  const json dep = field<json>(j, "departure", src);
  const double jd = field<double>(dep, "epoch_jd_tdb", src);
  s.departure = Epoch{std::floor(jd), jd - std::floor(jd)};
  s.departure_state_km = state6(dep, "state_km", src);
  s.arrival_state_km = state6(field<json>(j, "arrival", src), "target_state_km", src);
  s.tof_days = field<double>(j, "tof_days", src);
  s.stages = field<int>(j, "stages", src);
  s.steps_per_stage = field<int>(j, "steps_per_stage", src);
  const json pr = field<json>(j, "problem", src);
  s.departure_body = pr.value("departure_body", "");
  s.arrival_body = pr.value("arrival_body", "");
  if (!(s.mass_kg > 0) || !(s.thrust_n > 0) || !(s.isp_s > 0) || !(s.tof_days > 0) || s.stages < 1 ||
      s.steps_per_stage < 1)
    throw SolutionError(src + ": spacecraft, tof_days, stages and steps_per_stage must be positive");
  return s;
}

ddp::PhaseTrajectory guess_from_json(const json& j, const std::string& src, const RendezvousProblem& p) {
  const json tr = field<json>(j, "trajectory", src);
  if (!tr.is_array() || tr.size() < 2) throw SolutionError(src + ": 'trajectory' must be an array of stages");
  const int n_src = static_cast<int>(tr.size()) - 1;
  Eigen::MatrixXd usrc(3, n_src);
  for (int k = 0; k < n_src; ++k) {
    const json& row = tr[static_cast<std::size_t>(k)];
    usrc(0, k) = field<double>(row, "throttle", src);
    usrc(1, k) = field<double>(row, "yaw_rad", src);
    usrc(2, k) = field<double>(row, "pitch_rad", src);
  }
  if (!usrc.allFinite()) throw SolutionError(src + ": non-finite control in 'trajectory'");
  const int N = p.spec().stages;
  ddp::PhaseTrajectory t;
  t.u.resize(3, N);
  for (int k = 0; k < N; ++k) {
    // Stage k's midpoint in the source's stage grid (same time of flight fraction).
    const int ks = std::min(n_src - 1, static_cast<int>(std::floor((k + 0.5) * n_src / N)));
    t.u.col(k) = usrc.col(ks);
  }
  t.u.row(0) = t.u.row(0).cwiseMax(0.0).cwiseMin(1.0);
  t.w.resize(0);
  t.lambda = Eigen::VectorXd::Zero(6);
  if (j.contains("multipliers")) {
    const auto l = field<std::vector<double>>(j, "multipliers", src);
    if (l.size() == 6)
      for (int i = 0; i < 6; ++i) t.lambda[i] = l[static_cast<std::size_t>(i)];
  }
  return t;
}

VerifyReport verify_solution(const json& j, const std::string& src, double rtol) {
  const RendezvousSpec s = spec_from_json(j, src);
  // The length is checked before anything of size `stages` is allocated.
  if (!j.contains("trajectory")) throw SolutionError(src + ": missing field 'trajectory'");
  const json& tr = j.at("trajectory");
  if (!tr.is_array() || tr.size() != static_cast<std::size_t>(s.stages) + 1)
    throw SolutionError(src + ": 'trajectory' has " + std::to_string(tr.is_array() ? tr.size() : 0) +
                        " entries; 'stages' = " + std::to_string(s.stages) + " needs stages + 1");
  const RendezvousProblem p(s);
  const ddp::PhaseTrajectory g = guess_from_json(j, src, p);
  Eigen::Matrix<double, 7, 1> x;
  x.head(6) = p.departure_nd();
  x[6] = 1.0;
  VerifyReport r;
  r.rtol = rtol;
  const double h = p.stage_duration_nd();
  for (int k = 0; k < s.stages; ++k) {
    Eigen::Matrix<double, 7, 1> x1;
    const Eigen::Matrix<double, 3, 1> u = g.u.col(k);
    AdaptiveStats st;
    try {
      rk87_adaptive(p.model(), x, u, k * h, (k + 1) * h, rtol, rtol * 1e-2, x1, &st);
    } catch (const std::runtime_error& e) {
      r.steps += st.accepted;
      r.integration_error = "stage " + std::to_string(k) + " of " + std::to_string(s.stages) + " (mass " +
                            std::to_string(x[6] * s.mass_kg) + " kg at its start): " + e.what();
      r.position_miss_km = r.velocity_miss_kms = std::numeric_limits<double>::infinity();
      r.final_mass_kg = x[6] * s.mass_kg;
      r.claimed_final_mass_kg = j.value("final_mass_kg", 0.0);
      return r;
    }
    r.steps += st.accepted;
    x = x1;
  }
  const auto& un = p.units();
  r.position_miss_km = un.length_km((x.head(3) - p.arrival_nd().head(3)).norm());
  r.velocity_miss_kms = un.speed_km_s((x.segment(3, 3) - p.arrival_nd().tail(3)).norm());
  r.final_mass_kg = x[6] * s.mass_kg;
  r.claimed_final_mass_kg = j.value("final_mass_kg", 0.0);
  return r;
}

}  // namespace spiral::problems
