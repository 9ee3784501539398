// Penumbra terminator detection and mesh adjustment (kinds/manyrev/eclipse_mesh.hpp).
#include <spiral/kinds/manyrev/eclipse_mesh.hpp>

#include <spiral/ddp/solver.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace spiral::problems {

namespace {
// The shadow geometry (eq. 5.4-5.7) at a state of p.
geo::ShadowGeometry geometry_at(const ManyRevProblem& p, const ManyRevProblem::State& x) {
  Eigen::Vector3d r, v;
  p.cartesian(x, r, v);
  return p.cartesian_model().shadow.geometry(x[0], r);
}
double terminator_margin(const geo::ShadowGeometry& g) { return g.body_nearer ? g.aD - (g.aSR + g.aBR) : M_PI; }
}  // namespace

double penumbra_margin(const ManyRevProblem& p, const ManyRevProblem::State& x) {
  return terminator_margin(geometry_at(p, x));
}

std::vector<PenumbraCrossing> find_penumbra_crossings(const ManyRevProblem& p, const ddp::PhaseTrajectory& t,
                                                      int samples) {
  if (!p.cartesian_model().shadow.enabled)
    throw std::invalid_argument("find_penumbra_crossings: the problem has no eclipse model");
  if (samples < 1) throw std::invalid_argument("find_penumbra_crossings: at least one sample per stage");
  const StageMap& map = p.stage_map();
  const int N = p.stages();
  if (t.x.cols() != N + 1 || t.u.cols() != N)
    throw std::invalid_argument("find_penumbra_crossings: the trajectory does not match the problem's stages");
  const geo::SmoothedShadow& shadow = p.cartesian_model().shadow;
  const ddp::VectorXd w(0);
  ddp::VectorXd xk(ManyRevProblem::nx), uk(ManyRevProblem::nu), out(ManyRevProblem::nx);
  std::vector<PenumbraCrossing> found;
  for (int k = 0; k < N; ++k) {
    xk = t.x.col(k);
    uk = t.u.col(k);
    const double t0 = p.stage_start(k), t1 = p.stage_start(k + 1);
    // The terminator margin and the band's along the stage's own transition from x_k
    // (the RK8 map over [t0, tau]).
    const auto margins = [&](double tau) -> std::array<double, 2> {
      if (tau != t0) map.propagate(xk, uk, w, t0, tau, out);
      const geo::ShadowGeometry g =
          geometry_at(p, tau == t0 ? ManyRevProblem::State(xk) : ManyRevProblem::State(out));
      return {terminator_margin(g), g.body_nearer ? shadow.argument(g) - kSunlitBand : 1.0};
    };
    double a = t0;
    std::array<double, 2> fa = margins(t0);
    for (int s = 1; s <= samples; ++s) {
      const double b = s == samples ? t1 : t0 + (t1 - t0) * s / samples;
      const std::array<double, 2> fb = margins(b);
      for (int which = 0; which < 2; ++which) {
        if ((fa[which] > 0.0) == (fb[which] > 0.0)) continue;
        // Bisection to 1e-12 of the stage: the margin is smooth but only sampled here.
        double lo = a, hi = b;
        const bool lo_positive = fa[which] > 0.0;
        for (int it = 0; it < 80 && std::abs(hi - lo) > 1e-12 * std::abs(t1 - t0); ++it) {
          const double mid = 0.5 * (lo + hi);
          if ((margins(mid)[which] > 0.0) == lo_positive) lo = mid;
          else hi = mid;
        }
        found.push_back({0.5 * (lo + hi), lo_positive, which == 0, k});
      }
      a = b;
      fa = fb;
    }
  }
  // In stage order: along |tau| (backward in time tau runs down).
  std::sort(found.begin(), found.end(),
            [](const PenumbraCrossing& x, const PenumbraCrossing& y) { return std::abs(x.tau) < std::abs(y.tau); });
  return found;
}

ManyRevSpec eclipse_refined_spec(const ManyRevSpec& base, const std::vector<PenumbraCrossing>& crossings, double snap) {
  ManyRevSpec s = base;
  s.mesh.clear();
  s.forced_coast.clear();
  const int n0 = s.stages();
  const double end = 2.0 * M_PI * s.revolutions, dtau = end / n0, tol = snap * dtau;
  // The crossings strictly inside (0, end) and away from each other by more than tol, in
  // the anomaly travelled |tau| (the spec's mesh; backward in time tau runs down), so that
  // an entry is towards the shadow along the stages.
  std::vector<PenumbraCrossing> c;
  for (PenumbraCrossing x : crossings) {
    x.tau = std::abs(x.tau);
    if (x.tau > tol && x.tau < end - tol && (c.empty() || x.tau - c.back().tau > tol)) c.push_back(x);
  }
  // Uniform points, less those within tol of a crossing, and the crossings.
  std::vector<double> pts;
  std::size_t j = 0;
  for (int k = 0; k <= n0; ++k) {
    const double tk = k == n0 ? end : k * dtau;
    while (j < c.size() && c[j].tau < tk - tol) pts.push_back(c[j++].tau);
    bool near = false;
    if (k > 0 && k < n0)
      for (std::size_t q = j; q < c.size() && c[q].tau <= tk + tol; ++q) near = near || std::abs(c[q].tau - tk) <= tol;
    if (!near) pts.push_back(tk);
  }
  std::sort(pts.begin(), pts.end());
  // Shadow intervals: from each entry to the next exit; before a first exit and after a
  // last entry the trajectory is in the shadow.
  std::vector<std::pair<double, double>> dark;
  std::vector<PenumbraCrossing> term;
  for (const auto& x : c)
    if (x.terminator) term.push_back(x);
  double open = (!term.empty() && !term.front().entry) ? 0.0 : -1.0;
  for (const auto& x : term) {
    if (x.entry) open = x.tau;
    else if (open >= 0.0) {
      dark.emplace_back(open, x.tau);
      open = -1.0;
    }
  }
  if (open >= 0.0) dark.emplace_back(open, end);
  s.mesh = pts;
  s.forced_coast.assign(pts.size() - 1, 0);
  std::size_t d = 0;
  for (std::size_t k = 0; k + 1 < pts.size(); ++k) {
    const double mid = 0.5 * (pts[k] + pts[k + 1]);
    while (d < dark.size() && dark[d].second < mid) ++d;
    if (d < dark.size() && mid > dark[d].first && mid < dark[d].second) s.forced_coast[k] = 1;
  }
  s.validate();
  return s;
}

EclipseMeshUpdate update_eclipse_mesh(const ManyRevSpec& base, const ManyRevProblem& p, const ddp::PhaseTrajectory& t,
                                      const ddp::Options& options, ddp::Observer* observer) {
  EclipseMeshUpdate r;
  const std::vector<PenumbraCrossing> c = find_penumbra_crossings(p, t);
  r.crossings = static_cast<int>(c.size());
  r.problem = std::make_unique<ManyRevProblem>(eclipse_refined_spec(base, c));
  ManyRevProblem& q = *r.problem;
  for (int k = 0; k < q.stages(); ++k) r.coast_stages += q.forced_coast(k) ? 1 : 0;
  std::vector<double> tau(static_cast<std::size_t>(p.stages()) + 1);
  for (int k = 0; k <= p.stages(); ++k) tau[static_cast<std::size_t>(k)] = p.stage_start(k);
  ddp::PhaseTrajectory g;
  g.u = resample_manyrev_controls(tau, t.u, q);
  g.w.resize(0);
  g.lambda = t.lambda;
  r.trajectory = ddp::Trajectory{g};
  q.set_energy_homotopy(0.0);
  ddp::Solver solver(q, options);
  r.summary = solver.solve(r.trajectory, observer);
  return r;
}

}  // namespace spiral::problems
