// A many-revolution solution as a table of states (kinds/manyrev/state_table.hpp).
#include "spiral/kinds/manyrev/state_table.hpp"

#include "spiral/astro/exchange.hpp"
#include "spiral/dynamics/rk8.hpp"
#include "spiral/io/json.hpp"
#include "spiral/kinds/manyrev/manyrev.hpp"

#include <array>
#include <stdexcept>

namespace spiral::problems {

using nlohmann::json;

StateTable manyrev_state_table(const json& j, const std::string& src, int per_stage, double rtol) {
  if (per_stage < 1) throw std::invalid_argument("manyrev_state_table: per_stage must be at least 1");
  const ManyRevSpec spec = manyrev_spec_from_json(j, src);
  const ManyRevProblem p(spec);
  const auto& u = p.units();
  const ManyRevTrajectoryArrays a = read_manyrev_trajectory(j, src, p.stages());
  const auto& [td, th, al, be, mk, rk, vk] = a;
  const auto N = static_cast<std::size_t>(p.stages());

  StateTable t;
  t.object_name = spec.name.empty() ? "SPACECRAFT" : spec.name;
  t.source = src;
  t.frame = solution_io::field<std::string>(j, "frame", src);  // as manyrev_solution_to_json wrote it
  t.oem_frame = "ICRF";
  if (spec.central_body == "mars") {
    t.center = "MARS";
    t.to_oem = icrf_from_ecliptic_j2000() * mars_equatorial_from_ecliptic(spec.epoch).transpose();
    t.oem_frame_note = "States rotated from the solution's Mars equator frame (IAU pole at the epoch) to ICRF axes";
  } else {
    t.center = "EARTH";
  }
  auto set_control = [&](StateRow& row, std::size_t k) {
    if (k >= N) return;
    row.throttle = p.forced_coast(static_cast<int>(k)) ? 0.0 : th[k];
    row.alpha_rad = al[k];
    row.beta_rad = be[k];
    row.direction = rsw_direction(row.r_km, row.v_kms, row.alpha_rad, row.beta_rad);
  };

  if (per_stage == 1) {
    t.provenance = "rows: the solution's stage boundaries";
    for (std::size_t k = 0; k <= N; ++k) {
      StateRow row;
      row.t = spec.epoch.plus_days(td[k]);
      row.r_km = Eigen::Vector3d(rk[k][0], rk[k][1], rk[k][2]);
      row.v_kms = Eigen::Vector3d(vk[k][0], vk[k][1], vk[k][2]);
      row.mass_kg = mk[k];
      row.stage = static_cast<int>(k);
      set_control(row, k);
      t.rows.push_back(row);
    }
  } else {
    t.provenance = reintegrated_provenance("in the anomaly (eq. 4.13)", rtol, per_stage);
    // From the spec's initial orbit in Cartesian form, as spiral verify does.
    const geo::CartesianSundman& model = p.cartesian_model();
    Eigen::Matrix<double, 8, 1> x, x1;
    x[0] = 0.0;
    for (int i = 0; i < 3; ++i) {
      x[1 + i] = u.length_nd(spec.initial_rv[static_cast<std::size_t>(i)]);
      x[4 + i] = u.speed_nd(spec.initial_rv[static_cast<std::size_t>(3 + i)]);
    }
    x[7] = u.mass_nd(spec.mass_kg);
    auto push = [&](std::size_t k, bool with_control) {
      StateRow row;
      row.t = spec.epoch.plus_days(u.time_days(x[0]));
      row.r_km = x.segment<3>(1) * u.du_km;
      row.v_kms = x.segment<3>(4) * u.vu_km_s();
      row.mass_kg = u.mass_kg(x[7]);
      row.stage = static_cast<int>(k);
      if (with_control) set_control(row, k);
      t.rows.push_back(row);
    };
    for (std::size_t k = 0; k < N; ++k) {
      const double a = p.stage_start(static_cast<int>(k)), b = p.stage_start(static_cast<int>(k) + 1);
      StateRow tmp;
      set_control(tmp, k);
      const Eigen::Vector3d c(tmp.throttle, al[k], be[k]);
      for (int i = 0; i < per_stage; ++i) {
        push(k, true);
        const double t0 = a + (b - a) * i / per_stage, t1 = a + (b - a) * (i + 1) / per_stage;
        try {
          rk87_adaptive(model, x, c, t0, t1, rtol, rtol * 1e-3, x1);
        } catch (const std::runtime_error& e) {
          throw ReintegrationFailure(src + ": the re-integration in anomaly failed in stage " + std::to_string(k) +
                                     ": " + e.what());
        }
        x = x1;
      }
    }
    push(N, false);
  }
  try {
    sort_rows_in_time(t);
  } catch (const std::invalid_argument&) {
    throw SolutionError(src + ": 'trajectory.t_days' is neither increasing nor decreasing");
  }
  return t;
}

}  // namespace spiral::problems
