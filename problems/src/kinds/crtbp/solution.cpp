// CRTBP solution files and their verification (kinds/crtbp/solution.hpp).
#include <spiral/kinds/crtbp/solution.hpp>

#include <spiral/dynamics/rk8.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <variant>
#include <vector>

namespace spiral::problems {

using nlohmann::json;
using solution_io::field;
using solution_io::state6;

namespace {
json vec(const Eigen::Ref<const Eigen::VectorXd>& v) { return solution_io::number_array(v); }
// A row's control as the file's control set writes it: [throttle, yaw, pitch] or
// [u_x, u_y, u_z] (kinds/crtbp/solution.hpp).
Eigen::Vector3d row_control(const json& row, bool cartesian, const std::string& src) {
  if (cartesian) return {field<double>(row, "ux", src), field<double>(row, "uy", src), field<double>(row, "uz", src)};
  return {field<double>(row, "throttle", src), field<double>(row, "yaw_rad", src), field<double>(row, "pitch_rad", src)};
}
// The file's control set must be the problem's.
void require_control(const json& j, const CrtbpSpec& s, const std::string& src) {
  const std::string file = j.value("control", std::string("rsw"));
  if (file != s.control_name())
    throw SolutionError(src + ": its controls are \"" + file + "\" and the problem's are \"" + s.control_name() +
                        "\" (transfer.control)");
}
// Controls within their bounds: a throttle in [0, 1], Cartesian components in [-1, 1].
void clamp_controls(Eigen::Ref<Eigen::MatrixXd> u, bool cartesian) {
  if (cartesian) u = u.cwiseMax(-1.0).cwiseMin(1.0);
  else u.row(0) = u.row(0).cwiseMax(0.0).cwiseMin(1.0);
}
double distance(const Eigen::Ref<const Eigen::VectorXd>& x, double cx) {
  return std::sqrt((x[0] - cx) * (x[0] - cx) + x[1] * x[1] + x[2] * x[2]);
}
}  // namespace

json crtbp_solution_to_json(const CrtbpTransferProblem& p, const ddp::PhaseTrajectory& t, const ddp::Summary& sum,
                            const std::string& config_text) {
  const CrtbpSpec& s = p.spec();
  const Units& u = p.units();
  json j;
  j["format"] = "spiral-crtbp-solution";
  j["format_version"] = 1;
  j["problem"] = {{"kind", "crtbp"}, {"name", s.name}};
  j["frame"] = "Earth-Moon synodic frame (thesis sec. 2.3): barycentric, x from the Earth to the Moon, z along the "
               "frame's angular velocity; nondimensional (lengths in R, times in 1/omega)";
  j["units"] = {{"state", "nondimensional"}, {"mass", "kg"}, {"thrust", "N"}, {"isp", "s"}, {"angles", "rad"},
                {"time", "days since departure"}};
  j["constants"] = {{"mu", s.mu}, {"length_km", s.length_km}, {"time_s", s.time_s}, {"g0_m_s2", kG0_m_s2},
                    {"day_s", kDay_s}};
  j["spacecraft"] = {{"mass_kg", s.mass_kg}, {"thrust_n", s.thrust_n}, {"isp_s", s.isp_s}};
  j["control"] = s.control_name();
  if (s.cartesian()) {
    j["control_model"] = "thrust components ux, uy, uz over the maximum thrust in the synodic frame (thesis eq. 2.4), "
                         "|u| <= 1 by a stage penalty, mass flow of the mass-leak norm sqrt(u.u + eps_T) (eq. 2.9), "
                         "constant over each stage; 'throttle' is |u|";
    j["mass_leak"] = s.mass_leak;
    j["thrust_norm_weight"] = s.thrust_norm_weight;
  } else if (s.synodic()) {
    j["control_model"] = "throttle u in [0,1], angles alpha and beta in the synodic frame, direction cos(beta) "
                         "[cos(alpha) x + sin(alpha) y] + sin(beta) z, constant over each stage";
  } else {
    j["control_model"] = "throttle u in [0,1], yaw alpha and pitch beta in the RSW frame about the Moon (thesis eq. "
                         "2.10-2.11, R along the Moon-spacecraft line, W along r2 x v), constant over each stage";
  }
  j["departure"] = {{"orbit_state", vec(s.departure_orbit)}, {"phase_days", s.departure_phase_days},
                    {"state", vec(p.departure_nd())}};
  j["arrival"] = {{"orbit_state", vec(s.arrival_orbit)}, {"phase_days", s.arrival_phase_days},
                  {"target_state", vec(p.target_nd())}};
  j["path"] = {{"earth_distance_min_km", s.earth_distance_min_km}, {"moon_distance_min_km", s.moon_distance_min_km},
               {"weight", s.distance_penalty}};
  j["tof_days"] = s.tof_days;
  j["stages"] = s.stages;
  j["steps_per_stage"] = s.steps_per_stage;
  const int N = s.stages;
  const double h_days = s.tof_days / N;
  json st = json::array();
  double min_e = std::numeric_limits<double>::infinity(), min_m = min_e;
  for (int k = 0; k <= N; ++k) {
    json row = {{"k", k}, {"t_days", k * h_days}, {"x", vec(t.x.col(k).head(6))}, {"mass_kg", u.mass_kg(t.x(6, k))}};
    if (k < N) {
      if (s.cartesian()) {
        row["ux"] = t.u(0, k);
        row["uy"] = t.u(1, k);
        row["uz"] = t.u(2, k);
        row["throttle"] = t.u.col(k).norm();
      } else {
        row["throttle"] = t.u(0, k);
        row["yaw_rad"] = t.u(1, k);
        row["pitch_rad"] = t.u(2, k);
      }
    }
    min_e = std::min(min_e, distance(t.x.col(k), -s.mu));
    min_m = std::min(min_m, distance(t.x.col(k), 1.0 - s.mu));
    st.push_back(row);
  }
  j["trajectory"] = st;
  j["final_mass_kg"] = u.mass_kg(t.x(6, N));
  j["propellant_kg"] = s.mass_kg - u.mass_kg(t.x(6, N));
  const CrtbpVec6 psi = t.x.col(N).head(6) - p.target_nd();
  j["constraint_norm"] = psi.norm();
  j["miss_position_km"] = u.length_km(psi.head(3).norm());
  j["miss_velocity_kms"] = u.speed_km_s(psi.tail(3).norm());
  j["min_earth_distance_km"] = u.length_km(min_e);  // at the stage points
  j["min_moon_distance_km"] = u.length_km(min_m);
  j["multipliers"] = vec(t.lambda);
  j["summary"] = summary_to_json(sum);
  j["config"] = config_text;
  return j;
}

json crtbp_solution_to_json(const CrtbpMultiPhaseProblem& p, const ddp::Trajectory& t, const ddp::Summary& sum,
                            const std::string& config_text) {
  // The header of a one-phase file over the whole transfer, then the phases' rows.
  CrtbpSpec whole = p.spec();
  const std::vector<double> dur = p.phase_durations_days(t);
  whole.phases.clear();
  whole.tof_days = 0.0;
  whole.stages = 0;
  for (std::size_t i = 0; i < dur.size(); ++i) {
    whole.tof_days += dur[i];
    whole.stages += p.spec().phases[i].stages;
  }
  whole.arrival_phase_days = p.target_phase_days(t);
  whole.free_tof = whole.free_phase = false;
  const CrtbpTransferProblem head(whole);
  ddp::PhaseTrajectory flat;
  flat.x.resize(7, whole.stages + 1);
  flat.u.resize(3, whole.stages);
  int k0 = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const int n = p.spec().phases[i].stages;
    flat.x.middleCols(k0, n) = t[i].x.leftCols(n);
    flat.u.middleCols(k0, n) = t[i].u;
    k0 += n;
  }
  flat.x.col(whole.stages) = t.back().x.col(p.spec().phases.back().stages);
  flat.lambda = t.back().lambda;
  json j = crtbp_solution_to_json(head, flat, sum, config_text);
  json phases = json::array();
  double t0 = 0.0;
  k0 = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const int n = p.spec().phases[i].stages;
    for (int k = 0; k <= n; ++k) j["trajectory"][static_cast<std::size_t>(k0 + k)]["t_days"] = t0 + dur[i] * k / n;
    json ph = {{"stages", n}, {"tof_days", dur[i]}, {"first_stage", k0}, {"initial_state", vec(t[i].x.col(0))},
               {"multipliers", vec(t[i].lambda)}};
    if (i + 1 < t.size()) ph["continuity_norm"] = (t[i].x.col(n) - t[i + 1].x.col(0)).norm();  // ||psi_i||
    phases.push_back(ph);
    t0 += dur[i];
    k0 += n;
  }
  j["phases"] = phases;
  // The whole transfer's ||psi||: the target miss and every phase's continuity.
  double c2 = std::pow(j["constraint_norm"].get<double>(), 2);
  for (const auto& ph : phases)
    if (ph.contains("continuity_norm")) c2 += std::pow(ph["continuity_norm"].get<double>(), 2);
  j["constraint_norm"] = std::sqrt(c2);
  return j;
}

bool is_crtbp_solution(const json& j) {
  return j.is_object() && j.contains("format") && j["format"] == "spiral-crtbp-solution";
}

CrtbpSpec crtbp_spec_from_json(const json& j, const std::string& src) {
  if (!is_crtbp_solution(j))
    throw SolutionError(src + ": not a CRTBP solution file (field 'format' must be \"spiral-crtbp-solution\")");
  CrtbpSpec s;
  const json c = field<json>(j, "constants", src);
  s.mu = field<double>(c, "mu", src);
  s.length_km = field<double>(c, "length_km", src);
  s.time_s = field<double>(c, "time_s", src);
  const json sc = field<json>(j, "spacecraft", src);
  s.mass_kg = field<double>(sc, "mass_kg", src);
  s.thrust_n = field<double>(sc, "thrust_n", src);
  s.isp_s = field<double>(sc, "isp_s", src);
  const json dep = field<json>(j, "departure", src), arr = field<json>(j, "arrival", src);
  s.departure_orbit = state6(dep, "orbit_state", src);
  s.departure_phase_days = field<double>(dep, "phase_days", src);
  s.arrival_orbit = state6(arr, "orbit_state", src);
  s.arrival_phase_days = field<double>(arr, "phase_days", src);
  if (j.contains("path")) {
    const json pa = field<json>(j, "path", src);
    s.earth_distance_min_km = field<double>(pa, "earth_distance_min_km", src);
    s.moon_distance_min_km = field<double>(pa, "moon_distance_min_km", src);
    s.distance_penalty = field<double>(pa, "weight", src);
  }
  s.tof_days = field<double>(j, "tof_days", src);
  s.stages = field<int>(j, "stages", src);
  s.steps_per_stage = field<int>(j, "steps_per_stage", src);
  s.name = field<json>(j, "problem", src).value("name", "");
  const std::string control = j.value("control", std::string("rsw"));
  if (!s.set_control(control))
    throw SolutionError(src + ": field 'control' = \"" + control +
                        "\": expected \"rsw\", \"synodic\" or \"cartesian\"");
  if (s.cartesian()) {
    s.mass_leak = field<double>(j, "mass_leak", src);
    s.thrust_norm_weight = field<double>(j, "thrust_norm_weight", src);
    if (!(s.mass_leak > 0 && s.mass_leak < 1) || !(s.thrust_norm_weight > 0))
      throw SolutionError(src + ": 'mass_leak' must be in (0, 1) and 'thrust_norm_weight' positive");
  }
  // A multi-phase file's header is its whole transfer (one phase of all its stages);
  // the phases are read by crtbp_guess_from_json and the rows' times by the verifier.
  if (!(s.mu > 0 && s.mu < 0.5) || !(s.length_km > 0) || !(s.time_s > 0))
    throw SolutionError(src + ": 'constants' must have mu in (0, 0.5) and positive length_km and time_s");
  if (!(s.mass_kg > 0) || !(s.thrust_n > 0) || !(s.isp_s > 0) || !(s.tof_days > 0) || s.stages < 1 ||
      s.steps_per_stage < 1)
    throw SolutionError(src + ": spacecraft, tof_days, stages and steps_per_stage must be positive");
  if (!(s.earth_distance_min_km >= 0) || !(s.moon_distance_min_km >= 0) || !(s.distance_penalty >= 0))
    throw SolutionError(src + ": 'path' distances and weight must not be negative");
  return s;
}

ddp::PhaseTrajectory crtbp_guess_from_json(const json& j, const std::string& src, const CrtbpTransferProblem& p) {
  if (!is_crtbp_solution(j))
    throw SolutionError(src + ": not a CRTBP solution file (field 'format' must be \"spiral-crtbp-solution\")");
  const json tr = field<json>(j, "trajectory", src);
  if (!tr.is_array() || tr.size() < 2) throw SolutionError(src + ": 'trajectory' must be an array of stages");
  const int n_src = static_cast<int>(tr.size()) - 1;
  const bool cart = p.spec().cartesian();
  require_control(j, p.spec(), src);
  Eigen::MatrixXd usrc(3, n_src);
  for (int k = 0; k < n_src; ++k) usrc.col(k) = row_control(tr[static_cast<std::size_t>(k)], cart, src);
  if (!usrc.allFinite()) throw SolutionError(src + ": non-finite control in 'trajectory'");
  const int N = p.spec().stages;
  ddp::PhaseTrajectory t;
  t.u.resize(3, N);
  for (int k = 0; k < N; ++k) {
    const int ks = std::min(n_src - 1, static_cast<int>(std::floor((k + 0.5) * n_src / N)));
    t.u.col(k) = usrc.col(ks);
  }
  clamp_controls(t.u, cart);
  t.w = p.initial_parameters();
  t.lambda = Eigen::VectorXd::Zero(6);
  if (j.contains("multipliers")) {
    const auto l = field<std::vector<double>>(j, "multipliers", src);
    if (l.size() == 6 && std::all_of(l.begin(), l.end(), [](double v) { return std::isfinite(v); }))
      for (int i = 0; i < 6; ++i) t.lambda[i] = l[static_cast<std::size_t>(i)];
  }
  return t;
}

ddp::Trajectory crtbp_guess_from_json(const json& j, const std::string& src, const CrtbpMultiPhaseProblem& p) {
  if (!is_crtbp_solution(j))
    throw SolutionError(src + ": not a CRTBP solution file (field 'format' must be \"spiral-crtbp-solution\")");
  const auto& phases = p.spec().phases;
  if (!j.contains("phases") || !j["phases"].is_array() || j["phases"].size() != phases.size())
    throw SolutionError(src + ": 'phases' must list " + std::to_string(phases.size()) +
                        " phases to start this multi-phase problem from it");
  const json tr = field<json>(j, "trajectory", src);
  const bool cart = p.spec().cartesian();
  require_control(j, p.spec(), src);
  ddp::Trajectory t = p.first_iterate();
  for (std::size_t i = 0; i < phases.size(); ++i) {
    const json& ph = j["phases"][i];
    const int n = field<int>(ph, "stages", src), k0 = field<int>(ph, "first_stage", src);
    if (n != phases[i].stages || k0 < 0 || static_cast<std::size_t>(k0 + n) >= tr.size())
      throw SolutionError(src + ": phase " + std::to_string(i) + " has " + std::to_string(n) + " stages; the config " +
                          std::to_string(phases[i].stages));
    for (int k = 0; k < n; ++k) t[i].u.col(k) = row_control(tr[static_cast<std::size_t>(k0 + k)], cart, src);
    clamp_controls(t[i].u, cart);
    int jw = 0;
    if (phases[i].free_tof) t[i].w[jw++] = p.units().days_nd(field<double>(ph, "tof_days", src));
    if (i + 1 == phases.size() && p.spec().free_phase)
      t[i].w[jw++] = p.units().days_nd(field<double>(field<json>(j, "arrival", src), "phase_days", src));
    if (i > 0) {
      const auto x0 = field<std::vector<double>>(ph, "initial_state", src);
      if (x0.size() != 7) throw SolutionError(src + ": a phase's 'initial_state' has 7 entries");
      for (int a = 0; a < 7; ++a) t[i].w[jw + a] = x0[static_cast<std::size_t>(a)];
    }
    if (ph.contains("multipliers")) {
      const auto l = field<std::vector<double>>(ph, "multipliers", src);
      if (static_cast<Eigen::Index>(l.size()) == t[i].lambda.size())
        for (std::size_t a = 0; a < l.size(); ++a) t[i].lambda[static_cast<Eigen::Index>(a)] = l[a];
    }
    if (!t[i].u.allFinite() || !t[i].w.allFinite() || !t[i].lambda.allFinite())
      throw SolutionError(src + ": non-finite control, parameter or multiplier in phase " + std::to_string(i));
  }
  return t;
}

namespace {

using State7 = Eigen::Matrix<double, 7, 1>;

// What a re-integration of a solution file needs, as verify_crtbp_solution and
// crtbp_state_table read it: the problem of its header (one phase of all its stages),
// the dynamics of its control set, the stage controls, the rows' stage times, and each
// phase's first stage and initial state (the departure for the first).
struct CrtbpFileTransfer {
  CrtbpSpec spec;
  CrtbpTransferProblem problem;
  std::variant<CrtbpThrust, CrtbpSynodicThrust, CrtbpCartesianThrust> model;
  ddp::PhaseTrajectory controls;
  std::vector<double> tk;  // stage k starts at tk[k], nondimensional; tk[N] the end
  std::vector<int> starts{0};
  std::vector<State7> initial;

  CrtbpFileTransfer(const json& j, const std::string& src)
      : spec(crtbp_spec_from_json(j, src)),
        problem(checked(j, src, spec)),
        model(visit_crtbp_model(spec, problem.units(), [](const auto& m, auto) { return decltype(model)(m); })) {
    controls = crtbp_guess_from_json(j, src, problem);
    const json& tr = j["trajectory"];
    const Units& un = problem.units();
    // The stage times from the rows (uniform for one phase; per phase for several).
    tk.resize(static_cast<std::size_t>(spec.stages) + 1);
    for (std::size_t k = 0; k < tk.size(); ++k) {
      tk[k] = un.days_nd(field<double>(tr[k], "t_days", src));
      if (!std::isfinite(tk[k]) || (k > 0 && !(tk[k] > tk[k - 1])))
        throw SolutionError(src + ": 'trajectory' row " + std::to_string(k) + ": t_days must increase");
    }
    if (std::abs(un.time_days(tk.back()) - spec.tof_days) > 1e-9 * spec.tof_days)
      throw SolutionError(src + ": the last row's t_days is not 'tof_days'");
    State7 x0;
    x0 << problem.departure_nd(), 1.0;
    initial.push_back(x0);
    if (!j.contains("phases")) return;
    const json& ph = j["phases"];
    if (!ph.is_array() || ph.empty()) throw SolutionError(src + ": 'phases' must be a non-empty array");
    for (std::size_t i = 1; i < ph.size(); ++i) {
      const int k0 = field<int>(ph[i], "first_stage", src);
      const auto xs = field<std::vector<double>>(ph[i], "initial_state", src);
      if (k0 <= starts.back() || k0 >= spec.stages || xs.size() != 7)
        throw SolutionError(src + ": 'phases' entry " + std::to_string(i) + " has a bad first_stage or initial_state");
      State7 xi;
      for (int a = 0; a < 7; ++a) xi[a] = xs[static_cast<std::size_t>(a)];
      if (!xi.allFinite()) throw SolutionError(src + ": non-finite 'initial_state' in 'phases'");
      starts.push_back(k0);
      initial.push_back(xi);
    }
  }

  // Calls f(model) with the dynamics of the file's control set (built once, above).
  template <class F>
  void with_model(F&& f) const {
    std::visit([&](const auto& m) { f(m); }, model);
  }

 private:
  static const CrtbpSpec& checked(const json& j, const std::string& src, const CrtbpSpec& s) {
    const json& tr = field<json>(j, "trajectory", src);
    if (!tr.is_array() || tr.size() != static_cast<std::size_t>(s.stages) + 1)
      throw SolutionError(src + ": 'trajectory' has " + std::to_string(tr.is_array() ? tr.size() : 0) +
                          " entries; 'stages' = " + std::to_string(s.stages) + " needs stages + 1");
    return s;
  }
};

// The thrust acceleration of `model` at x with the stage control u (nondimensional): its
// right-hand side less the same right-hand side at zero control (no thrust in every
// control set), so whatever the control set. Both evaluations share the ballistic part
// to the last bit, so a coast gives exactly zero; against crtbp_ballistic's own
// evaluation, rounding left a residue whose direction was noise.
template <class Model>
Eigen::Vector3d thrust_acceleration(const Model& model, const State7& x, const Eigen::Vector3d& u) {
  std::array<double, 7> xa{}, dx{}, dx0{};
  const std::array<double, 3> pa{u[0], u[1], u[2]}, p0{};
  for (int i = 0; i < 7; ++i) xa[static_cast<std::size_t>(i)] = x[i];
  model.rhs(xa, pa, 0.0, dx);
  model.rhs(xa, p0, 0.0, dx0);
  return {dx[3] - dx0[3], dx[4] - dx0[4], dx[5] - dx0[5]};
}

}  // namespace

CrtbpVerifyReport verify_crtbp_solution(const json& j, const std::string& src, double rtol) {
  const CrtbpFileTransfer f(j, src);
  const CrtbpSpec& s = f.spec;
  const CrtbpTransferProblem& p = f.problem;
  const ddp::PhaseTrajectory& g = f.controls;
  const std::vector<double>& tk = f.tk;
  CrtbpVerifyReport r;
  r.rtol = rtol;
  r.claimed_final_mass_kg = j.value("final_mass_kg", 0.0);
  r.claimed_psi_norm = j.value("constraint_norm", 0.0);
  State7 x = f.initial.front();
  double min_e = distance(x, -s.mu), min_m = distance(x, 1.0 - s.mu);
  const Units& un = p.units();
  // A multi-phase solution is verified phase by phase: each from its recorded initial
  // state, its end against the next phase's (the continuity psi_i of eq. 7.6d, mass
  // included), the last against the target.
  const std::vector<int>& starts = f.starts;
  const std::vector<State7>& initial = f.initial;
  double continuity2 = 0.0;
  std::size_t seg = 0;
  if (s.cartesian()) r.max_thrust_norm = g.u.colwise().norm().maxCoeff();
  for (int k = 0; k < s.stages; ++k) {
    if (seg + 1 < starts.size() && k == starts[seg + 1]) {
      continuity2 += (x - initial[seg + 1]).squaredNorm();
      x = initial[++seg];
    }
    const Eigen::Vector3d uk = g.u.col(k);
    const double h = tk[static_cast<std::size_t>(k) + 1] - tk[static_cast<std::size_t>(k)];
    // Sub-stages so that the closest approaches are seen between the stage points.
    constexpr int kSub = 8;
    for (int q = 0; q < kSub; ++q) {
      Eigen::Matrix<double, 7, 1> x1;
      AdaptiveStats st;
      const double t0 = tk[static_cast<std::size_t>(k)] + q * h / kSub, t1 = tk[static_cast<std::size_t>(k)] + (q + 1) * h / kSub;
      try {
        f.with_model([&](const auto& model) { rk87_adaptive(model, x, uk, t0, t1, rtol, rtol * 1e-2, x1, &st); });
      } catch (const std::runtime_error& e) {
        r.steps += st.accepted;
        r.integration_error = "stage " + std::to_string(k) + " of " + std::to_string(s.stages) + ": " + e.what();
        r.psi_norm = r.position_miss_km = r.velocity_miss_kms = std::numeric_limits<double>::infinity();
        r.final_mass_kg = un.mass_kg(x[6]);
        return r;
      }
      r.steps += st.accepted;
      x = x1;
      min_e = std::min(min_e, distance(x, -s.mu));
      min_m = std::min(min_m, distance(x, 1.0 - s.mu));
    }
  }
  const CrtbpVec6 psi = x.head<6>() - p.target_nd();
  r.psi_norm = std::sqrt(psi.squaredNorm() + continuity2);
  r.continuity_norm = std::sqrt(continuity2);
  r.position_miss_km = un.length_km(psi.head<3>().norm());
  r.velocity_miss_kms = un.speed_km_s(psi.tail<3>().norm());
  r.final_mass_kg = un.mass_kg(x[6]);
  r.min_earth_distance_km = un.length_km(min_e);
  r.min_moon_distance_km = un.length_km(min_m);
  return r;
}

StateTable crtbp_state_table(const json& j, const std::string& src, int per_stage, double rtol) {
  if (per_stage < 1) throw std::invalid_argument("crtbp_state_table: per_stage must be at least 1");
  const CrtbpFileTransfer f(j, src);
  const CrtbpSpec& s = f.spec;
  const Units& un = f.problem.units();
  const json& tr = j["trajectory"];
  const auto N = static_cast<std::size_t>(s.stages);
  StateTable t;
  t.object_name = s.name.empty() ? "SPACECRAFT" : s.name;
  t.source = src;
  t.center = "EARTH-MOON BARYCENTER";
  char units[160];
  std::snprintf(units, sizeof units, "length unit %.17g km, time unit %.17g s, mu %.17g", s.length_km, s.time_s, s.mu);
  t.frame = std::string("Earth-Moon synodic frame (thesis sec. 2.3): barycentric, rotating with the primaries, x from "
                        "the Earth to the Moon, z along the frame's angular velocity; ") +
            units;
  t.has_epochs = false;
  t.oem_refusal = "a CRTBP solution has no epochs and its synodic frame rotates with the primaries, where an OEM "
                  "needs TDB epochs and an inertial frame; --format csv writes its states in the synodic frame";
  t.angles = s.cartesian() ? "empty: the controls are thrust components, thesis eq. 2.4, and throttle is their norm"
             : s.synodic() ? "alpha and beta in the synodic frame: direction cos(beta) [cos(alpha) x + sin(alpha) y] + "
                           "sin(beta) z"
                         : "yaw and pitch in the RSW frame about the Moon, thesis eq. 2.10-2.11";
  auto push = [&](const State7& x, double tau, std::size_t k, bool with_control) {
    StateRow row;
    row.t_days = un.time_days(tau);
    for (int i = 0; i < 3; ++i) {
      row.r_km[i] = un.length_km(x[i]);
      row.v_kms[i] = un.speed_km_s(x[3 + i]);
    }
    row.mass_kg = un.mass_kg(x[6]);
    row.stage = static_cast<int>(k);
    if (with_control) {
      const Eigen::Vector3d u = f.controls.u.col(static_cast<Eigen::Index>(k));
      // The direction of the model's own thrust acceleration at this state.
      Eigen::Vector3d a = Eigen::Vector3d::Zero();
      f.with_model([&](const auto& model) { a = thrust_acceleration(model, x, u); });
      const double an = a.norm();
      row.throttle = s.cartesian() ? u.norm() : u[0];
      if (!s.cartesian()) {
        row.alpha_rad = u[1];
        row.beta_rad = u[2];
      }
      row.direction = an > 0.0 ? Eigen::Vector3d(a / an) : Eigen::Vector3d::Zero();
    }
    t.rows.push_back(row);
  };
  if (per_stage == 1) {
    t.provenance = "rows: the solution's stage boundaries (a row that starts a phase holds that phase's initial state)";
    for (std::size_t k = 0; k <= N; ++k) {
      const auto xs = field<std::vector<double>>(tr[k], "x", src);
      if (xs.size() != 6) throw SolutionError(src + ": 'trajectory' row " + std::to_string(k) + ": 'x' has 6 entries");
      State7 x;
      for (int i = 0; i < 6; ++i) x[i] = xs[static_cast<std::size_t>(i)];
      x[6] = un.mass_nd(field<double>(tr[k], "mass_kg", src));
      if (!x.allFinite()) throw SolutionError(src + ": non-finite state in 'trajectory' row " + std::to_string(k));
      push(x, f.tk[k], k, k < N);
    }
    return t;
  }
  t.provenance =
      reintegrated_provenance("in the CRTBP", rtol, per_stage, ", each phase from its own initial state (as spiral verify does)");
  State7 x = f.initial.front();
  std::size_t seg = 0;
  for (std::size_t k = 0; k < N; ++k) {
    if (seg + 1 < f.starts.size() && static_cast<int>(k) == f.starts[seg + 1]) x = f.initial[++seg];
    const Eigen::Vector3d u = f.controls.u.col(static_cast<Eigen::Index>(k));
    const double a = f.tk[k], b = f.tk[k + 1];
    for (int i = 0; i < per_stage; ++i) {
      const double t0 = a + (b - a) * i / per_stage, t1 = a + (b - a) * (i + 1) / per_stage;
      push(x, t0, k, true);
      State7 x1;
      try {
        f.with_model([&](const auto& model) { rk87_adaptive(model, x, u, t0, t1, rtol, rtol * 1e-2, x1); });
      } catch (const std::runtime_error& e) {
        throw ReintegrationFailure(src + ": the re-integration in the CRTBP failed in stage " + std::to_string(k) +
                                   ": " + e.what());
      }
      x = x1;
    }
  }
  push(x, f.tk[N], N, false);
  return t;
}

}  // namespace spiral::problems
