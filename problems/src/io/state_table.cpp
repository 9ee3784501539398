// Trajectory tables and the formats `spiral export` writes (state_table.hpp).
#include "spiral/io/state_table.hpp"

#include "spiral/astro/exchange.hpp"
#include "spiral/io/json.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace spiral::problems {

namespace {

// "%.*f" of one number into the stream (iostreams' own formatting is locale-bound).
void put(std::ostream& os, const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  os << buf;
}

// Epochs to the microsecond: a 0.5 us rounding moves a geocentric state by < 5 mm.
std::string oem_epoch(const Epoch& t) { return format_epoch_tdb(t, 6); }

void oem_writer(std::ostream& os, const StateTable& t, const std::string& creation_utc) {
  write_oem(os, t, creation_utc);
}
void csv_writer(std::ostream& os, const StateTable& t, const std::string&) { write_csv(os, t); }

}  // namespace

Eigen::Vector3d rsw_direction(const Eigen::Vector3d& r, const Eigen::Vector3d& v, double alpha, double beta) {
  const Eigen::Vector3d rh = r.normalized();
  const Eigen::Vector3d wh = r.cross(v).normalized();
  const Eigen::Vector3d sh = wh.cross(rh);
  return std::cos(beta) * std::sin(alpha) * rh + std::cos(beta) * std::cos(alpha) * sh + std::sin(beta) * wh;
}

std::string reintegrated_provenance(std::string_view how, double rtol, int per_stage, std::string_view tail) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g, %d per stage", rtol, per_stage);
  return "rows: the solution's controls re-integrated " + std::string(how) + " by adaptive RK8(7), rtol " + buf +
         std::string(tail);
}

void sort_rows_in_time(StateTable& t) {
  auto& rows = t.rows;
  if (rows.size() < 2) return;
  auto later = [](const StateRow& a, const StateRow& b) { return b.t.days_since(a.t) > 0.0; };
  bool increasing = true, decreasing = true;
  for (std::size_t i = 0; i + 1 < rows.size(); ++i) {
    increasing = increasing && later(rows[i], rows[i + 1]);
    decreasing = decreasing && later(rows[i + 1], rows[i]);
  }
  if (increasing) return;
  if (!decreasing) throw std::invalid_argument("state table: the row times are neither increasing nor decreasing");
  // Row i held the control of the interval to row i + 1. Reversed, that interval starts
  // at (old) row i + 1: each control and stage moves one row on, and the last row in
  // time (the old first) holds none.
  const int stages = rows.front().stage > rows.back().stage ? rows.front().stage : rows.back().stage;
  for (std::size_t i = rows.size() - 1; i > 0; --i) {
    rows[i].throttle = rows[i - 1].throttle;
    rows[i].alpha_rad = rows[i - 1].alpha_rad;
    rows[i].beta_rad = rows[i - 1].beta_rad;
    rows[i].direction = rows[i - 1].direction;
    rows[i].stage = rows[i - 1].stage;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  rows[0].throttle = rows[0].alpha_rad = rows[0].beta_rad = nan;
  rows[0].direction.setConstant(nan);
  rows[0].stage = std::max(stages, rows[1].stage + 1);
  std::reverse(rows.begin(), rows.end());
}

void write_oem(std::ostream& os, const StateTable& t, const std::string& creation_utc) {
  if (!t.oem_refusal.empty()) throw SolutionError(t.source + ": --format oem: " + t.oem_refusal);
  if (t.rows.empty()) throw std::invalid_argument("OEM: no states to write");
  if (t.oem_frame.empty() || t.center.empty()) throw std::invalid_argument("OEM: the table names no frame or centre");
  os << "CCSDS_OEM_VERS = 2.0\n";
  os << "COMMENT Written by Spiral from " << t.source << "\n";
  if (!t.provenance.empty()) os << "COMMENT " << t.provenance << "\n";
  os << "CREATION_DATE = " << creation_utc << "\n";
  os << "ORIGINATOR = SPIRAL\n\n";
  os << "META_START\n";
  os << "OBJECT_NAME = " << (t.object_name.empty() ? "SPACECRAFT" : t.object_name) << "\n";
  os << "OBJECT_ID = " << (t.object_name.empty() ? "SPACECRAFT" : t.object_name) << "\n";
  os << "CENTER_NAME = " << t.center << "\n";
  os << "REF_FRAME = " << t.oem_frame << "\n";
  os << "TIME_SYSTEM = TDB\n";
  os << "START_TIME = " << oem_epoch(t.rows.front().t) << "\n";
  os << "STOP_TIME = " << oem_epoch(t.rows.back().t) << "\n";
  // Position and velocity at two rows determine a cubic (Hermite) between them; the
  // acceleration jumps at every stage boundary, so higher degrees gain nothing there.
  os << "INTERPOLATION = HERMITE\n";
  os << "INTERPOLATION_DEGREE = 3\n";
  os << "META_STOP\n\n";
  if (!t.oem_frame_note.empty()) os << "COMMENT " << t.oem_frame_note << "\n";
  os << "COMMENT Mass, throttle and thrust direction are in the CSV export (--format csv)\n";
  for (const StateRow& row : t.rows) {
    const Eigen::Vector3d r = t.to_oem * row.r_km, v = t.to_oem * row.v_kms;
    os << oem_epoch(row.t);
    for (int i = 0; i < 3; ++i) put(os, " %.6f", r[i]);
    for (int i = 0; i < 3; ++i) put(os, " %.9f", v[i]);
    os << "\n";
  }
}

void write_csv(std::ostream& os, const StateTable& t) {
  os << "# Spiral trajectory of " << (t.object_name.empty() ? "?" : t.object_name) << " from " << t.source << "\n";
  os << "# frame: " << t.frame << "; centre: " << t.center;
  os << (t.has_epochs ? "; time scale: TDB\n" : "; time: days since departure\n");
  if (!t.provenance.empty()) os << "# " << t.provenance << "\n";
  os << "# throttle, alpha_rad, beta_rad (" << t.angles
     << ") and ux, uy, uz (the unit thrust direction in the frame) are held until the next row; empty on the "
        "last\n";
  os << (t.has_epochs ? "epoch_tdb,jd_tdb" : "t_days")
     << ",x_km,y_km,z_km,vx_km_s,vy_km_s,vz_km_s,mass_kg,throttle,alpha_rad,beta_rad,ux,uy,uz,stage\n";
  // A number, or an empty cell for NaN (no control on the last row, no angles).
  auto cell = [&os](double v) {
    if (std::isfinite(v)) put(os, ",%.9f", v);
    else os << ",";
  };
  for (const StateRow& row : t.rows) {
    if (t.has_epochs) {
      os << format_epoch_tdb(row.t, 6);
      put(os, ",%.9f", row.t.jd());  // to ~40 us (the epoch column is exact to the microsecond)
    } else {
      put(os, "%.9f", row.t_days);  // to ~0.1 ms
    }
    for (int i = 0; i < 3; ++i) put(os, ",%.6f", row.r_km[i]);
    for (int i = 0; i < 3; ++i) put(os, ",%.9f", row.v_kms[i]);
    put(os, ",%.6f", row.mass_kg);
    cell(row.throttle);
    cell(row.alpha_rad);
    cell(row.beta_rad);
    for (int i = 0; i < 3; ++i) cell(row.direction[i]);
    os << "," << row.stage << "\n";
  }
}

const std::vector<ExportFormat>& export_formats() {
  static const std::vector<ExportFormat> formats{
      {"oem", "CCSDS OEM 2.0 ephemeris (KVN): epochs, positions and velocities", oem_writer},
      {"csv", "CSV: epoch, state, mass, throttle and thrust direction per row", csv_writer},
  };
  return formats;
}

const ExportFormat* find_export_format(std::string_view name) {
  for (const auto& f : export_formats())
    if (f.name == name) return &f;
  return nullptr;
}

std::string known_export_formats() {
  std::string s;
  for (const auto& f : export_formats()) s += (s.empty() ? "" : ", ") + std::string(f.name);
  return s;
}

}  // namespace spiral::problems
