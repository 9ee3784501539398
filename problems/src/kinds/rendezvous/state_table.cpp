// A rendezvous solution as a table of states (kinds/rendezvous/state_table.hpp).
#include "spiral/kinds/rendezvous/state_table.hpp"

#include "spiral/astro/exchange.hpp"
#include "spiral/dynamics/rk8.hpp"
#include "spiral/io/json.hpp"
#include "spiral/kinds/rendezvous/rendezvous.hpp"
#include "spiral/kinds/rendezvous/solution.hpp"

#include <array>
#include <stdexcept>

namespace spiral::problems {

using nlohmann::json;
using solution_io::field;

StateTable rendezvous_state_table(const json& j, const std::string& src, int per_stage, double rtol) {
  if (per_stage < 1) throw std::invalid_argument("rendezvous_state_table: per_stage must be at least 1");
  const RendezvousSpec s = spec_from_json(j, src);
  const json tr = field<json>(j, "trajectory", src);
  const auto N = static_cast<std::size_t>(s.stages);
  if (!tr.is_array() || tr.size() != N + 1)
    throw SolutionError(src + ": 'trajectory' has " + std::to_string(tr.is_array() ? tr.size() : 0) +
                        " entries; 'stages' = " + std::to_string(s.stages) + " needs stages + 1");
  StateTable t;
  t.object_name = s.departure_body + "-" + s.arrival_body;
  t.source = src;
  t.center = "SUN";
  t.frame = field<std::string>(j, "frame", src);  // as solution_to_json wrote it
  t.oem_frame = "ICRF";
  t.to_oem = icrf_from_ecliptic_j2000();
  t.oem_frame_note = "States rotated from the J2000 ecliptic of the solution (JPL's, obliquity 84381.448 arcsec) to ICRF axes";
  std::vector<std::array<double, 3>> ctrl(N);
  for (std::size_t k = 0; k < N; ++k)
    ctrl[k] = {field<double>(tr[k], "throttle", src), field<double>(tr[k], "yaw_rad", src),
               field<double>(tr[k], "pitch_rad", src)};
  auto set_control = [&](StateRow& row, std::size_t k) {
    if (k >= N) return;
    row.throttle = ctrl[k][0];
    row.alpha_rad = ctrl[k][1];
    row.beta_rad = ctrl[k][2];
    row.direction = rsw_direction(row.r_km, row.v_kms, row.alpha_rad, row.beta_rad);
  };

  if (per_stage == 1) {
    t.provenance = "rows: the solution's stage boundaries";
    for (std::size_t k = 0; k <= N; ++k) {
      StateRow row;
      row.t = s.departure.plus_days(field<double>(tr[k], "t_days", src));
      const auto r = field<std::array<double, 3>>(tr[k], "r_km", src);
      const auto v = field<std::array<double, 3>>(tr[k], "v_kms", src);
      row.r_km = Eigen::Vector3d(r[0], r[1], r[2]);
      row.v_kms = Eigen::Vector3d(v[0], v[1], v[2]);
      row.mass_kg = field<double>(tr[k], "mass_kg", src);
      row.stage = static_cast<int>(k);
      set_control(row, k);
      t.rows.push_back(row);
    }
    return t;
  }

  t.provenance = reintegrated_provenance("from the departure state", rtol, per_stage);
  const RendezvousProblem p(s);
  const auto& un = p.units();
  Eigen::Matrix<double, 7, 1> x, x1;
  for (int i = 0; i < 6; ++i) x[i] = p.departure_nd()[i];  // (x.head(6) = ... trips g++ 12's -Warray-bounds)
  x[6] = 1.0;
  const double h = p.stage_duration_nd();
  auto push = [&](double tau, std::size_t k, bool with_control) {
    StateRow row;
    row.t = s.departure.plus_days(un.time_days(tau));
    for (int i = 0; i < 3; ++i) {
      row.r_km[i] = un.length_km(x[i]);
      row.v_kms[i] = un.speed_km_s(x[3 + i]);
    }
    row.mass_kg = x[6] * s.mass_kg;
    row.stage = static_cast<int>(k);
    if (with_control) set_control(row, k);
    t.rows.push_back(row);
  };
  for (std::size_t k = 0; k < N; ++k) {
    const Eigen::Vector3d u(ctrl[k][0], ctrl[k][1], ctrl[k][2]);
    for (int i = 0; i < per_stage; ++i) {
      const double a = (static_cast<double>(k) + static_cast<double>(i) / per_stage) * h;
      const double b = (static_cast<double>(k) + static_cast<double>(i + 1) / per_stage) * h;
      push(a, k, true);
      try {
        rk87_adaptive(p.model(), x, u, a, b, rtol, rtol * 1e-2, x1);
      } catch (const std::runtime_error& e) {
        throw ReintegrationFailure(src + ": the re-integration failed in stage " + std::to_string(k) + ": " + e.what());
      }
      x = x1;
    }
  }
  push(static_cast<double>(N) * h, N, false);
  return t;
}

}  // namespace spiral::problems
