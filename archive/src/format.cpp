// Text rendering of archive contents for the command line.
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "spiral/archive/archive.hpp"

namespace spiral::archive {

std::string jd_to_iso_date(double jd) {
  // The integer algorithm below is exact for JD >= 0 (-4712); beyond that,
  // and for absurd values, say what the number was rather than invent a date.
  if (!std::isfinite(jd) || jd < 0.0 || jd > 1e8) return fmt::format("JD {}", jd);
  // Day number of the civil day containing jd (days start at JD .5), then
  // E. G. Richards' conversion of a day number to the Gregorian calendar.
  const auto J = static_cast<std::int64_t>(std::floor(jd + 0.5));
  const std::int64_t f = J + 1401 + (((4 * J + 274277) / 146097) * 3) / 4 - 38;
  const std::int64_t e = 4 * f + 3;
  const std::int64_t g = (e % 1461) / 4;
  const std::int64_t h = 5 * g + 2;
  const std::int64_t day = (h % 153) / 5 + 1;
  const std::int64_t month = (h / 153 + 2) % 12 + 1;
  const std::int64_t year = e / 1461 - 4716 + (12 + 2 - month) / 12;
  return fmt::format("{:04}-{:02}-{:02}", year, month, day);
}

namespace {

// Terminal columns of a UTF-8 string: one per code point, which holds for
// everything this table prints (ASCII, '‖', 'ψ').
std::size_t display_width(const std::string& s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xC0) != 0x80;
  return n;
}

}  // namespace

std::string format_table(const std::vector<SolutionRecord>& records, const DateFormatter& date) {
  struct Column {
    const char* header;
    bool left;
  };
  // The island of a distributed run and a many-revolution transfer's N_rev: only when
  // some record has them.
  bool islands = false, revolutions = false;
  for (const auto& r : records) {
    islands = islands || r.rank > 0;
    revolutions = revolutions || r.revolutions.has_value();
  }
  std::vector<Column> columns = {{"id", false}, {"run", false}, {"hop", false}};
  if (islands) columns.push_back({"island", false});
  for (const Column& c : {Column{"final mass kg", false}, Column{"departure", true}, Column{"arrival", true},
                          Column{"TOF days", false}})
    columns.push_back(c);
  if (revolutions) columns.push_back({"N_rev", false});
  for (const Column& c : {Column{"‖ψ‖", false}, Column{"iterations", false}, Column{"found at (s)", false}})
    columns.push_back(c);
  const std::size_t ncol = columns.size();
  const auto to_date = [&](double jd) { return date ? date(jd) : jd_to_iso_date(jd); };
  // A record without an epoch (a CRTBP transfer: departure JD 0, arrival JD its time of
  // flight in days) has no dates to print.
  const auto dates = [&](const SolutionRecord& r) {
    return r.t0_jd == 0.0 ? std::pair<std::string, std::string>{"-", "-"}
                          : std::pair<std::string, std::string>{to_date(r.t0_jd), to_date(r.tf_jd)};
  };

  std::vector<std::vector<std::string>> rows;
  rows.reserve(records.size() + 1);
  rows.emplace_back();
  for (const auto& c : columns) rows.back().emplace_back(c.header);
  for (const auto& r : records) {
    std::vector<std::string> row{fmt::format("{}", r.id), fmt::format("{}", r.run_id), fmt::format("{}", r.hop)};
    if (islands) row.push_back(fmt::format("{}", r.rank));
    const auto [dep, arr] = dates(r);
    for (std::string x : {fmt::format("{:.3f}", r.final_mass_kg), dep, arr, fmt::format("{:.2f}", r.tof_days)})
      row.push_back(std::move(x));
    if (revolutions) row.push_back(r.revolutions ? fmt::format("{:g}", *r.revolutions) : std::string("-"));
    for (std::string x : {fmt::format("{:.2e}", r.constraint_norm), fmt::format("{}", r.ddp_iterations),
                          fmt::format("{:.1f}", r.wall_time_s)})
      row.push_back(std::move(x));
    rows.push_back(std::move(row));
  }

  std::vector<std::size_t> width(ncol, 0);
  for (const auto& row : rows)
    for (std::size_t c = 0; c < ncol; ++c) width[c] = std::max(width[c], display_width(row[c]));

  std::string out;
  const auto emit = [&](const std::vector<std::string>& row) {
    std::string line;
    for (std::size_t c = 0; c < ncol; ++c) {
      const std::string pad(width[c] - display_width(row[c]), ' ');
      if (c > 0) line += "  ";
      line += columns[c].left ? row[c] + pad : pad + row[c];
    }
    // Left-aligned cells pad on the right; no line ends in blanks.
    line.erase(line.find_last_not_of(' ') + 1);
    out += line;
    out += '\n';
  };
  emit(rows.front());
  std::vector<std::string> rule;
  for (std::size_t c = 0; c < ncol; ++c) rule.emplace_back(width[c], '-');
  emit(rule);
  for (std::size_t i = 1; i < rows.size(); ++i) emit(rows[i]);
  return out;
}

}  // namespace spiral::archive
