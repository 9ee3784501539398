// A solution as a table of states in time, and the formats other tools read it in:
// `spiral export FILE.json --format NAME`. Each problem kind builds the table from its
// solution file (tools/spiral/kinds.hpp, ProblemKind::states); the writers here know
// nothing of the kinds. A new format is a writer and a line in export_formats().
#pragma once

#include <spiral/astro/ephemeris.hpp>

#include <Eigen/Core>

#include <limits>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace spiral::problems {

struct StateRow {
  Epoch t;                // TDB (a table without epochs: unused)
  double t_days = 0.0;    // days since departure (written for a table without epochs)
  Eigen::Vector3d r_km = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_kms = Eigen::Vector3d::Zero();
  double mass_kg = 0.0;
  // The control held from this row to the next (rows are in increasing time; a
  // backward transfer's stage k runs from row k + 1 to row k): the throttle in [0, 1]
  // (0 on a forced coast), the two angles of the control set (StateTable::angles; NaN for
  // a control set without angles) and the unit thrust direction in the table's frame at
  // this row's state, which the kind computes. NaN on the last row.
  double throttle = std::numeric_limits<double>::quiet_NaN();
  double alpha_rad = std::numeric_limits<double>::quiet_NaN();
  double beta_rad = std::numeric_limits<double>::quiet_NaN();
  Eigen::Vector3d direction = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  int stage = 0;  // the solution's stage this row starts (the last row: the number of stages)
};

struct StateTable {
  std::string object_name;  // the problem's name
  std::string source;       // the solution file
  std::string center;       // OEM CENTER_NAME: "SUN", "EARTH", "MARS"
  std::string frame;        // the solution's frame, in words (the rows are in it)
  // The OEM REF_FRAME the OEM writer rotates the rows into, and that rotation.
  std::string oem_frame;
  Eigen::Matrix3d to_oem = Eigen::Matrix3d::Identity();
  std::string oem_frame_note;  // what the rotation is, for the OEM's COMMENT lines
  // How the rows were obtained (stage points of the solution, or its re-integration).
  std::string provenance;
  // What alpha_rad and beta_rad are, for the CSV's comment lines.
  std::string angles = "the RSW angles of thesis eq. 2.10-2.11";
  // A table without epochs (the CRTBP: its time is the days since departure) has CSV rows
  // with t_days in place of the epoch columns.
  bool has_epochs = true;
  // Non-empty: why the table cannot be an OEM (write_oem throws a SolutionError with it).
  std::string oem_refusal;
  std::vector<StateRow> rows;  // increasing time
};

// The unit thrust direction of RSW angles (thesis eq. 2.10): cos(beta) sin(alpha) r_hat
// + cos(beta) cos(alpha) s_hat + sin(beta) w_hat at the state r, v.
Eigen::Vector3d rsw_direction(const Eigen::Vector3d& r, const Eigen::Vector3d& v, double alpha, double beta);

// The provenance of rows re-integrated by a kind: "rows: the solution's controls
// re-integrated <how> by adaptive RK8(7), rtol <rtol>, <per_stage> per stage<tail>".
std::string reintegrated_provenance(std::string_view how, double rtol, int per_stage, std::string_view tail = {});

// Puts the rows in increasing time (a backward transfer's come in decreasing time),
// moving each interval's control and stage to the row that starts it in time. std::invalid_argument
// if the times are neither increasing nor decreasing.
void sort_rows_in_time(StateTable& t);

// CCSDS OEM 2.0 in KVN (CCSDS 502.0-B-3): header, one metadata block (object, centre,
// REF_FRAME, TDB, start and stop), then "epoch x y z vx vy vz" in km and km/s with
// microsecond epochs. `creation_utc` is the CREATION_DATE. SolutionError (naming the
// source) for a table with an oem_refusal.
void write_oem(std::ostream& os, const StateTable& t, const std::string& creation_utc);
// CSV with a header row: epoch (ISO TDB), jd_tdb (or t_days, a table without epochs),
// x_km..vz_km_s, mass_kg, throttle, alpha_rad, beta_rad, ux, uy, uz (the row's unit
// thrust direction in the frame), stage; '#' lines first name the frame and the source.
void write_csv(std::ostream& os, const StateTable& t);

struct ExportFormat {
  std::string_view name;         // --format
  std::string_view description;  // for --help and messages
  void (*write)(std::ostream& os, const StateTable& t, const std::string& creation_utc);
};
const std::vector<ExportFormat>& export_formats();
// The format called `name`, or nullptr; known_export_formats() lists them for messages.
const ExportFormat* find_export_format(std::string_view name);
std::string known_export_formats();

}  // namespace spiral::problems
