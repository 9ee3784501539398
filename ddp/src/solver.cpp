// HDDP solver (thesis ch. 3). Notation follows the thesis: the augmented state
// of a stage is z = [x, u, w] (eq. 3.20), the cost-to-go of a stage is expanded
// over q = [u, x, w, lambda] (eq. 3.12, 3.25) and the optimal cost-to-go over
// r = [x, w, lambda] (eq. 3.17b). Every elimination of a block of variables
// (controls eq. 3.15/3.27, multipliers eq. 3.33/3.35, parameters eq. 3.36/3.37)
// is the same operation: solve a TRQP for the feed-forward step, form feedback
// gains from the shifted Hessian, and substitute b = A + K r into the quadratic
// model. `eliminate_block` implements it once.
#include <spiral/ddp/solver.hpp>
#include <spiral/ddp/trqp.hpp>

#include <Eigen/Eigenvalues>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>
#include <ostream>
#include <stdexcept>
#include <string>

namespace spiral::ddp {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

bool all_finite(const Eigen::Ref<const MatrixXd>& m) { return m.allFinite(); }

// CPU time of the calling thread: the work of a serial sweep, whatever else
// the machine is doing (wall time would count the time slices of others).
double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Quadratic model over [b; r]: value offset is tracked by the caller through ER.
struct Quadratic {
  VectorXd g;
  MatrixXd H;
  void resize(int n) {
    g.setZero(n);
    H.setZero(n, n);
  }
};

// Solves (S) K_f = R for the free rows, with S symmetric positive semidefinite
// up to rounding: eigenvalues are floored at a small fraction of the largest so
// that a singular direction (e.g. steering at zero throttle) gets no feedback
// instead of an infinite one, and at min_curvature (the gain bound) otherwise.
//
// With `rest` (the model's J_rr over the remaining states and parameters;
// Options::bound_convex_gains = false) the bound is applied only where
// feedback can bend the cost-to-go downward. Eigen-direction v_i of S
// (eigenvalue e_i) has the gain row r_i^T / e_i on them, r_i = R_r^T v_i, and
// adds -r_i r_i^T / e_i to the cost-to-go Hessian (eq. 3.27c in block form,
// J_rr - J_rb J_bb^-1 J_br). The directions are eliminated from the stiffest
// down; direction i keeps the light floor `convex_curvature` when the model
// restricted to the plane of v_i and r_i, with the directions before it
// eliminated, is convex,
//     e_i (r_i^T J_rr' r_i) >= |r_i|^4,
// for then its feedback leaves the cost-to-go curving upward along r_i. Where
// the plane is not convex, full feedback would bend the cost-to-go downward
// by |r_i|^2 / e_i, without limit as e_i -> 0, and that grows geometrically
// upstream: the gain is bounded (floor min_curvature). The multipliers are
// left out: the cost-to-go is linear in them at a phase's end and concave
// before, as a dual function is. `rest` is overwritten with J_rr' after all
// directions; ri and Hri are scratch.
void solve_gains(const SmallMat& S, const Eigen::Ref<const MatrixXd>& R, double min_curvature, double convex_curvature,
                 MatrixXd* rest, VectorXd& ri, VectorXd& Hri, Eigen::Ref<MatrixXd> K) {
  Eigen::SelfAdjointEigenSolver<SmallMat> es(S);
  const auto& ev = es.eigenvalues();
  const auto& V = es.eigenvectors();
  const double floor = std::max(1e-12 * ev.cwiseAbs().maxCoeff(), 1e-300);
  const int n = static_cast<int>(ev.size());
  SmallMat inv = SmallMat::Zero(S.rows(), S.cols());
  for (int j = 0; j < n; ++j) {
    const int i = rest ? n - 1 - j : j;  // eigenvalues ascend
    if (!(ev[i] > floor)) continue;
    double c = std::max(ev[i], min_curvature);
    if (rest) {
      const double e = std::max(ev[i], convex_curvature);
      ri.noalias() = R.leftCols(rest->rows()).transpose() * V.col(i);
      Hri.noalias() = (*rest) * ri;
      const double r2 = ri.squaredNorm();
      if (e * ri.dot(Hri) >= r2 * r2) c = e;
      rest->noalias() -= (1.0 / c) * ri * ri.transpose();
    }
    inv.noalias() += (1.0 / c) * V.col(i) * V.col(i).transpose();
  }
  K.noalias() = inv * R;
}

// Expected reduction ER (eq. 3.27a, 3.35a, 3.37a) and the sum of the absolute
// values of its contributions. Control and parameter steps predict decreases
// and multiplier steps (maximizers, eq. 3.33) increases; where they cancel,
// ER alone says nothing of the model's accuracy, so the acceptance test
// measures the model error against `scale` (for pure minimization steps this
// is exactly rho in [1 - eps, 1 + eps] of eq. 3.40).
struct Reduction {
  double value = 0.0;
  double scale = 0.0;
  bool radius_active = false;  // some control or parameter step was cut by the trust region
  void add(double x) {
    value += x;
    scale += std::abs(x);
  }
};

struct BlockElimination {
  VectorXd A;  // feed-forward step
  MatrixXd K;  // feedback on the remaining variables
  double nu = 0.0;  // trust-region multiplier of the step (> 0: on the boundary)
};

// Eliminates the leading nb variables b of the model (g, H) over [b; r] by
// minimizing (or maximizing, for multipliers: eq. 3.33) within the trust
// region ||D b|| <= delta (D = diag(scaling), identity when scaling is null;
// eq. 3.38) and the box lower <= b <= upper; writes the gains and the
// model over r alone (eq. 3.27, 3.35, 3.37) and adds the expected reduction
// of the step (eq. 3.27a, 3.35a, 3.37a). Returns false on numerical failure.
// Scratch storage of eliminate_block, sized on first use and reused: the
// backward sweep performs no heap allocation per stage once warm.
struct EliminationWorkspace {
  SmallVec gs, d, lo, hi, HbbA, HsA;
  SmallMat Hbs, Hs, S;
  MatrixXd R, Kf, HsK, Hrr;
  VectorXd ri, Hri;
};

bool eliminate_block(const Quadratic& in, int nb, bool maximize, const VectorXd* lower, const VectorXd* upper,
                     const VectorXd* scaling, double delta, double max_gain, bool bound_convex_gains,
                     int trailing_multipliers, BlockElimination& out, Quadratic& rest, Reduction& er,
                     EliminationWorkspace& ws, const unsigned char* no_feedback = nullptr) {
  const int n = static_cast<int>(in.g.size());
  const int nr = n - nb;
  if (nb == 0) {
    rest.g = in.g;
    rest.H = in.H;
    return true;
  }
  const double sgn = maximize ? -1.0 : 1.0;
  const auto gb = in.g.head(nb);
  const auto Hbb = in.H.topLeftCorner(nb, nb);
  const auto Hbr = in.H.topRightCorner(nb, nr);
  if (!gb.allFinite() || !Hbb.allFinite()) return false;
  ws.gs = sgn * gb;
  ws.Hbs = sgn * Hbb;
  if (scaling) ws.d = *scaling; else ws.d.setOnes(nb);
  if (lower) ws.lo = *lower; else ws.lo.setConstant(nb, -std::numeric_limits<double>::infinity());
  if (upper) ws.hi = *upper; else ws.hi.setConstant(nb, std::numeric_limits<double>::infinity());

  const BoundedTrqpResult tr = solve_bounded_trqp(ws.gs, ws.Hbs, ws.d, delta, ws.lo, ws.hi);
  out.nu = tr.nu;
  out.A = tr.step.head(nb);
  if (!out.A.allFinite()) return false;

  // Feedback gains on the free variables from the shifted Hessian (HDDP null-space method).
  // A variable at a bound in the nominal (lower or upper = 0 here) gets none, even when
  // its step leaves the bound: feedback that pushed it back past the bound would be
  // clipped by the forward pass, a first-order change the model does not predict, so
  // that rho stays away from 1 however small the radius (eq. 3.39-3.40) and the solve
  // stalls at the minimum radius. (Measured on a CRTBP cold start: throttles leaving 0
  // were clipped by 1e-9 against feed-forward steps of 2e-10 at a radius of 5e-10, rho
  // 0.5 for a thousand iterations.) With its feed-forward step alone the forward pass
  // stays in the box, and the model, with that row of K zero, is exact to first order
  // for the law the forward pass applies (the substitution below holds for any K).
  // The same holds for a variable near its bound whose feedback the forward pass did
  // clip (no_feedback, set by the solver after such a trial; see Solver::Impl::solve).
  out.K.setZero(nb, nr);
  int nf = 0;
  std::array<int, kTrqpMaxDim> free_idx{};
  for (int i = 0; i < nb; ++i)
    if (tr.is_free(i) && ws.lo[i] < 0.0 && ws.hi[i] > 0.0 && !(no_feedback && no_feedback[i]))
      free_idx[static_cast<std::size_t>(nf++)] = i;
  if (nf > 0 && nr > 0) {
    ws.S.resize(nf, nf);
    ws.R.resize(nf, nr);
    // Gains in the trust region's coordinates b~ = D b, where the shift is
    // nu I and the curvature floors below are stated: S~ = D^-1 (H + nu D^2) D^-1,
    // R~ = D^-1 R, and K = D^-1 K~.
    for (int a = 0; a < nf; ++a) {
      const double da = ws.d[free_idx[a]];
      for (int b = 0; b < nf; ++b) ws.S(a, b) = ws.Hbs(free_idx[a], free_idx[b]) / (da * ws.d[free_idx[b]]);
      ws.S(a, a) += tr.nu;
      ws.R.row(a) = (-sgn / da) * Hbr.row(free_idx[a]);
    }
    ws.Kf.resize(nf, nr);
    // Curvature below |g_f| / Delta is raised to it for the gains: a direction
    // flatter than that would have been cut by the trust region had the
    // gradient pointed along it, and unbounded feedback along nearly singular
    // directions (steering at low throttle) makes the cost-to-go explode.
    // Curvature below ||J_ur|| / max_gain is raised likewise, which bounds
    // the gains by max_gain (Options::max_feedback_gain): every gain, or with
    // Options::bound_convex_gains = false those of control and parameter
    // steps along which the model is not convex (solve_gains).
    double gf2 = 0.0;
    for (int a = 0; a < nf; ++a) {
      const double ga = gb[free_idx[a]] / ws.d[free_idx[a]];
      gf2 += ga * ga;
    }
    const double convex_curvature = std::sqrt(gf2) / delta;
    double min_curvature = convex_curvature;
    if (max_gain > 0.0) min_curvature = std::max(min_curvature, ws.R.norm() / max_gain);
    MatrixXd* rest_hessian = nullptr;
    const int nmin = nr - trailing_multipliers;  // r = [states and parameters; multipliers]
    if (!maximize && !bound_convex_gains && max_gain > 0.0 && nmin > 0) {
      ws.Hrr = in.H.block(nb, nb, nmin, nmin);
      ws.ri.resize(nmin);
      ws.Hri.resize(nmin);
      rest_hessian = &ws.Hrr;
    }
    solve_gains(ws.S, ws.R, min_curvature, convex_curvature, rest_hessian, ws.ri, ws.Hri, ws.Kf);
    for (int a = 0; a < nf; ++a) out.K.row(free_idx[a]) = ws.Kf.row(a) / ws.d[free_idx[a]];
  }

  // Substitute b = A + K r into the model (eq. 3.27b-j in block form). The
  // cost-to-go is propagated with the trust-region-shifted Hessian
  // H~ = H + nu D^2 on the free block, the Hessian the gains were computed
  // from (the thesis' "J_uu positive definite" of sec. 3.5.4): with the plain
  // H an indefinite stage would add -nu K^T K to V_xx and the sweep blows up
  // upstream. The expected reduction uses the plain H (eq. 3.27a).
  const auto gr = in.g.tail(nr);
  const auto Hrr = in.H.bottomRightCorner(nr, nr);
  ws.Hs = Hbb;
  for (int a = 0; a < nf; ++a) ws.Hs(free_idx[a], free_idx[a]) += sgn * tr.nu * ws.d[free_idx[a]] * ws.d[free_idx[a]];
  ws.HbbA.noalias() = Hbb * out.A;
  ws.HsA.noalias() = ws.Hs * out.A;
  ws.HsA += gb;
  rest.g.resize(nr);
  rest.g = gr;
  rest.g.noalias() += out.K.transpose() * ws.HsA;
  rest.g.noalias() += Hbr.transpose() * out.A;
  ws.HsK.resize(nb, nr);
  ws.HsK.noalias() = ws.Hs * out.K;
  rest.H.resize(nr, nr);
  rest.H = Hrr;
  rest.H.noalias() += out.K.transpose() * ws.HsK;
  rest.H.noalias() += out.K.transpose() * Hbr;
  rest.H.noalias() += Hbr.transpose() * out.K;
  for (int i = 0; i < nr; ++i)
    for (int j = i + 1; j < nr; ++j) rest.H(i, j) = rest.H(j, i) = 0.5 * (rest.H(i, j) + rest.H(j, i));
  er.add(gb.dot(out.A) + 0.5 * out.A.dot(ws.HbbA));
  return rest.g.allFinite() && rest.H.allFinite();
}

}  // namespace

// ---------------------------------------------------------------------------
// Forward simulation helpers

void forward_simulate(const Problem& problem, Trajectory& traj) {
  const int M = problem.num_phases();
  VectorExpansion g0;
  for (int i = 0; i < M; ++i) {
    const PhaseDims d = problem.dims(i);
    auto& ph = traj[static_cast<std::size_t>(i)];
    ph.x.resize(d.nx, d.stages + 1);
    problem.initial_state(i, ph.w, g0, false);
    ph.x.col(0) = g0.value;
    VectorXd xk(d.nx), uk(d.nu);
    for (int k = 0; k < d.stages; ++k) {
      xk = ph.x.col(k);
      uk = ph.u.col(k);
      problem.transition(i, k, xk, uk, ph.w, ph.x.col(k + 1));
    }
  }
}

Trajectory make_trajectory(const Problem& problem, const std::vector<VectorXd>& controls_per_phase,
                           const std::vector<VectorXd>& parameters_per_phase) {
  const int M = problem.num_phases();
  if (static_cast<int>(controls_per_phase.size()) != M || static_cast<int>(parameters_per_phase.size()) != M)
    throw std::invalid_argument("make_trajectory: one control and one parameter vector per phase expected");
  Trajectory traj(static_cast<std::size_t>(M));
  for (int i = 0; i < M; ++i) {
    const PhaseDims d = problem.dims(i);
    auto& ph = traj[static_cast<std::size_t>(i)];
    if (controls_per_phase[static_cast<std::size_t>(i)].size() != d.nu ||
        parameters_per_phase[static_cast<std::size_t>(i)].size() != d.nw)
      throw std::invalid_argument("make_trajectory: control or parameter size does not match the problem");
    ph.u = controls_per_phase[static_cast<std::size_t>(i)].replicate(1, d.stages);
    ph.w = parameters_per_phase[static_cast<std::size_t>(i)];
    ph.lambda.setZero(d.nc);
  }
  forward_simulate(problem, traj);
  return traj;
}

// ---------------------------------------------------------------------------
// Solver implementation

struct Solver::Impl {
  const Problem& prob;
  Options opt;
  int M = 0;

  struct PhaseData {
    PhaseDims d;
    int nz = 0, nq = 0, nr = 0, ny = 0;
    // Per-stage storage, preallocated once (crocoddyl-style model/data split).
    MatrixXd stm;   // nx x (nz N): d x_{k+1} / d z_k (eq. 3.21a)
    MatrixXd stt;   // nz x (nx nz N): block (k, i) is d2 x^i_{k+1} / d z_k^2 (eq. 3.21b)
    MatrixXd ff;    // nu x N: feed-forward A_k (eq. 3.15)
    MatrixXd fb;    // nu x (nr N): feedback [B_k C_k D_k] on [dx, dw, dlambda] (eq. 3.15)
    MatrixXd ulo, uhi;  // control bounds, nu x N
    VectorXd wlo, whi;
    VectorXd uscale;     // trust-region scaling D of the controls (eq. 3.38); empty: identity
    VectorXd wscale;     // the parameters' (Problem::parameter_scaling)
    MatrixXd Lg;    // nz x N stage-cost gradients (if any)
    MatrixXd LH;    // nz x (nz N) stage-cost Hessians (if any)
    MatrixXd vx;    // nx x N: V_x at x_{k+1} of the last backward sweep (for orient_idle_controls)
    // nu x N flags. clipped: the last forward pass clipped this control to its bound;
    // no_feedback: the backward sweep gives it no feedback gains (see solve()).
    Eigen::Matrix<unsigned char, Eigen::Dynamic, Eigen::Dynamic> clipped, no_feedback;
    bool stage_cost = false;
    // Inter-phase gains (eq. 3.33, 3.36): dlambda = A_l + K_l [dw, prev]; dw = A_w + K_w prev.
    BlockElimination lam, par;
    // Expansions at the nominal.
    VectorExpansion gamma;
    ScalarExpansion phi;
    VectorExpansion psi;
    double Lsum = 0.0;
  };
  std::vector<PhaseData> ph;
  std::vector<Eigen::VectorXd> sigma;  // penalty diagonal per phase

  // Workspaces.
  ScalarExpansion scratch_phi;
  VectorExpansion scratch_psi;
  Quadratic V, Q, tmpq;
  EliminationWorkspace ews;
  std::vector<std::pair<int, int>> jobs;  // (phase, stage) of every stage, for the parallel sweep
  int sweep_threads = 0;                  // Options::threads = 0: chosen after the first sweep
  MatrixXd G, VG;

  Impl(const Problem& p, Options o) : prob(p), opt(std::move(o)) {
    if (const std::string e = opt.validate(); !e.empty()) throw std::invalid_argument(e);
    M = prob.num_phases();
    if (M < 1) throw std::invalid_argument("problem has no phases");
    ph.resize(static_cast<std::size_t>(M));
    sigma.resize(static_cast<std::size_t>(M));
    for (int i = 0; i < M; ++i) {
      auto& P = ph[static_cast<std::size_t>(i)];
      P.d = prob.dims(i);
      const auto& d = P.d;
      if (d.nx < 1 || d.nu < 0 || d.nw < 0 || d.nc < 0 || d.stages < 1)
        throw std::invalid_argument("invalid phase dimensions");
      if (d.nu > kTrqpMaxDim || d.nc > kTrqpMaxDim || d.nw > kTrqpMaxDim)
        throw std::invalid_argument("too many controls, parameters or constraints for the TRQP");
      P.nz = d.nz();
      P.nq = d.nu + d.nx + d.nw + d.nc;
      P.nr = d.nx + d.nw + d.nc;
      P.ny = (i + 1 < M) ? d.nx + d.nw + prob.dims(i + 1).nx + prob.dims(i + 1).nw : d.nx + d.nw;
      const int N = d.stages;
      P.stm.setZero(d.nx, P.nz * N);
      P.stt.setZero(P.nz, d.nx * P.nz * N);
      P.ff.setZero(d.nu, N);
      P.fb.setZero(d.nu, P.nr * N);
      P.vx.setZero(d.nx, N);
      P.clipped.setZero(d.nu, N);
      P.no_feedback.setZero(d.nu, N);
      P.ulo.resize(d.nu, N);
      P.uhi.resize(d.nu, N);
      for (int k = 0; k < N; ++k) prob.control_bounds(i, k, P.ulo.col(k), P.uhi.col(k));
      P.wlo.resize(d.nw);
      P.whi.resize(d.nw);
      prob.parameter_bounds(i, P.wlo, P.whi);
      P.wscale.resize(d.nw);
      prob.parameter_scaling(i, P.wscale);
      if (!(P.wscale.array() > 0.0).all() || !P.wscale.allFinite())
        throw std::invalid_argument("Problem::parameter_scaling: phase " + std::to_string(i) +
                                    " has a scaling entry that is not positive and finite");
      if (!opt.control_scaling.empty()) {
        if (opt.control_scaling.size() == 1)
          P.uscale.setConstant(d.nu, opt.control_scaling[0]);
        else if (static_cast<int>(opt.control_scaling.size()) == d.nu)
          P.uscale = Eigen::Map<const VectorXd>(opt.control_scaling.data(), d.nu);
        else
          throw std::invalid_argument("control_scaling has " + std::to_string(opt.control_scaling.size()) +
                                      " entries; phase " + std::to_string(i) + " has " + std::to_string(d.nu) +
                                      " controls (give 1 or " + std::to_string(d.nu) + ")");
      }
      P.stage_cost = prob.has_stage_cost(i);
      if (P.stage_cost) {
        P.Lg.setZero(P.nz, N);
        P.LH.setZero(P.nz, P.nz * N);
      }
      VectorXd s(d.nc);
      if (opt.penalty.size() == 1) s.setConstant(opt.penalty[0]);
      else if (static_cast<int>(opt.penalty.size()) == d.nc)
        for (int c = 0; c < d.nc; ++c) s[c] = opt.penalty[static_cast<std::size_t>(c)];
      else
        throw std::invalid_argument("penalty: expected 1 or " + std::to_string(d.nc) + " entries");
      sigma[static_cast<std::size_t>(i)] = s;
    }
  }

  // y_i = [x_{i,N}, w_i, x_{i+1,0}, w_{i+1}] (eq. 3.10).
  VectorXd link_vector(const Trajectory& t, int i) const {
    const auto& P = ph[static_cast<std::size_t>(i)];
    VectorXd y(P.ny);
    const auto& a = t[static_cast<std::size_t>(i)];
    y.head(P.d.nx) = a.x.col(P.d.stages);
    y.segment(P.d.nx, P.d.nw) = a.w;
    if (i + 1 < M) {
      const auto& b = t[static_cast<std::size_t>(i + 1)];
      y.segment(P.d.nx + P.d.nw, b.x.rows()) = b.x.col(0);
      y.tail(b.w.size()) = b.w;
    }
    return y;
  }

  struct CostParts {
    double cost = 0.0, objective = 0.0, cnorm = 0.0;
  };

  // Cost J of eq. 3.9 with the augmented Lagrangian of eq. 3.8; with derivs,
  // stores the terminal expansions of every phase.
  bool evaluate(const Trajectory& t, CostParts& c, bool derivs) {
    c = CostParts{};
    double c2 = 0.0;
    for (int i = 0; i < M; ++i) {
      auto& P = ph[static_cast<std::size_t>(i)];
      const auto& a = t[static_cast<std::size_t>(i)];
      const VectorXd y = link_vector(t, i);
      // The nominal's expansions feed the backward sweep; a trial's values go to scratch.
      ScalarExpansion& phi = derivs ? P.phi : scratch_phi;
      VectorExpansion& psis = derivs ? P.psi : scratch_psi;
      prob.phase_objective(i, y, phi, derivs);
      prob.phase_constraints(i, y, psis, derivs);
      const VectorXd& psi = psis.value;
      const VectorXd& s = sigma[static_cast<std::size_t>(i)];
      c.objective += phi.value;
      c.cost += phi.value + a.lambda.dot(psi) + psi.dot(s.cwiseProduct(psi));
      c2 += psi.squaredNorm();
      P.Lsum = 0.0;
      if (P.stage_cost) {
        ScalarExpansion L;
        VectorXd xk(P.d.nx), uk(P.d.nu);
        for (int k = 0; k < P.d.stages; ++k) {
          xk = a.x.col(k);
          uk = a.u.col(k);
          prob.stage_cost(i, k, xk, uk, a.w, L, false);
          P.Lsum += L.value;
        }
        c.cost += P.Lsum;
        c.objective += P.Lsum;
      }
    }
    c.cnorm = std::sqrt(c2);
    return std::isfinite(c.cost) && std::isfinite(c.cnorm);
  }

  // Augmented Lagrangian phi~ of phase i (eq. 3.8) expanded over [y_i, lambda_i].
  void augmented_terminal(int i, const VectorXd& lambda, Quadratic& out) const {
    const auto& P = ph[static_cast<std::size_t>(i)];
    const int ny = P.ny, nc = P.d.nc;
    const VectorXd& s = sigma[static_cast<std::size_t>(i)];
    const VectorXd& psi = P.psi.value;
    out.resize(ny + nc);
    const VectorXd weight = lambda + 2.0 * s.cwiseProduct(psi);
    out.g.head(ny) = P.phi.grad + P.psi.jac.transpose() * weight;
    out.g.tail(nc) = psi;
    out.H.topLeftCorner(ny, ny) = P.phi.hess + 2.0 * P.psi.jac.transpose() * s.asDiagonal() * P.psi.jac;
    for (int c = 0; c < nc; ++c) out.H.topLeftCorner(ny, ny) += weight[c] * P.psi.hess[static_cast<std::size_t>(c)];
    out.H.topRightCorner(ny, nc) = P.psi.jac.transpose();
    out.H.bottomLeftCorner(nc, ny) = P.psi.jac;
  }

  // STMs and STTs of every stage at the nominal, in parallel (sec. 4.2.4).
  bool stm_sweep(const Trajectory& t) {
    if (jobs.empty())
      for (int i = 0; i < M; ++i)
        for (int k = 0; k < ph[static_cast<std::size_t>(i)].d.stages; ++k) jobs.emplace_back(i, k);
    const int n = static_cast<int>(jobs.size());
    // Options::threads = 0: the first sweep runs serially and is timed.
    const int threads = opt.threads > 0 ? opt.threads : (sweep_threads > 0 ? sweep_threads : 1);
    const double cpu_start = thread_cpu_seconds();
    // Dynamic chunks: a thread the scheduler holds back does not hold up the others.
    const int chunk = std::max(1, n / (8 * threads));
    bool ok = true;
#pragma omp parallel num_threads(threads) reduction(&& : ok) if (threads > 1)
    {
      VectorXd xk, uk, xn;
      ScalarExpansion L;
#pragma omp for schedule(dynamic, chunk)
      for (int j = 0; j < n; ++j) {
        const auto [i, k] = jobs[static_cast<std::size_t>(j)];
        auto& P = ph[static_cast<std::size_t>(i)];
        const auto& a = t[static_cast<std::size_t>(i)];
        const int nx = P.d.nx, nz = P.nz;
        xk = a.x.col(k);
        uk = a.u.col(k);
        xn.resize(nx);
        TransitionOut out{Eigen::Map<VectorXd>(xn.data(), nx),
                          Eigen::Map<MatrixXd>(P.stm.data() + static_cast<std::ptrdiff_t>(k) * nx * nz, nx, nz),
                          Eigen::Map<MatrixXd>(P.stt.data() + static_cast<std::ptrdiff_t>(k) * nz * nx * nz, nz, nx * nz)};
        prob.transition_derivatives(i, k, xk, uk, a.w, out);
        ok = ok && out.stm.allFinite() && out.stt.allFinite();
        if (P.stage_cost) {
          prob.stage_cost(i, k, xk, uk, a.w, L, true);
          P.Lg.col(k) = L.grad;
          P.LH.middleCols(static_cast<Eigen::Index>(k) * nz, nz) = L.hess;
          ok = ok && L.grad.allFinite() && L.hess.allFinite();
        }
      }
    }
    if (opt.threads == 0 && sweep_threads == 0) {
      // Serial time of the sweep -> threads with at least parallel_work_per_thread_s each.
      const double serial = thread_cpu_seconds() - cpu_start;
      const double per = std::max(opt.parallel_work_per_thread_s, 1e-9);
      const int most = opt.max_threads > 0 ? std::min(opt.max_threads, omp_get_max_threads()) : omp_get_max_threads();
      sweep_threads = std::clamp(static_cast<int>(serial / per), 1, std::max(1, most));
    }
    for (int i = 0; i < M; ++i) {
      auto& P = ph[static_cast<std::size_t>(i)];
      prob.initial_state(i, t[static_cast<std::size_t>(i)].w, P.gamma, true);
    }
    return ok;
  }

  // Backward sweep (sec. 3.5) for trust-region radius delta; returns ER_{0,0}.
  bool backward_sweep(const Trajectory& t, double delta, Reduction& er) {
    er = Reduction{};
    for (int i = M - 1; i >= 0; --i) {
      auto& P = ph[static_cast<std::size_t>(i)];
      const auto& a = t[static_cast<std::size_t>(i)];
      const int nx = P.d.nx, nu = P.d.nu, nw = P.d.nw, nc = P.d.nc, nz = P.nz, nq = P.nq, nr = P.nr;
      if (i == M - 1) {
        // J*_N = phi~ (sec. 3.5.4, end): over [x_N, w, lambda] = r.
        augmented_terminal(i, a.lambda, V);
      }  // else V already holds the model over r from phase i+1's inter-phase step.

      G.setZero(nr, nq);
      G.block(nx, nu + nx, nw, nw).setIdentity();
      G.block(nx + nw, nz, nc, nc).setIdentity();
      VectorXd lo(nu), hi(nu);
      BlockElimination el;
      const VectorXd* uscale = P.uscale.size() > 0 ? &P.uscale : nullptr;
      for (int k = P.d.stages - 1; k >= 0; --k) {
        const auto stm = P.stm.middleCols(static_cast<Eigen::Index>(k) * nz, nz);
        P.vx.col(k) = V.g.head(nx);  // V_x at x_{k+1}
        // Lifted Jacobian of r' = [f(z), w, lambda] with respect to q = [u, x, w, lambda].
        G.block(0, 0, nx, nu) = stm.middleCols(nx, nu);
        G.block(0, nu, nx, nx) = stm.leftCols(nx);
        G.block(0, nu + nx, nx, nw) = stm.rightCols(nw);
        // eq. 3.26: Q_q = L_q + G^T V_r, Q_qq = L_qq + G^T V_rr G + V_x^i Phi^{i,..}.
        Q.g.resize(nq);
        Q.g.noalias() = G.transpose() * V.g;
        VG.resize(nr, nq);
        VG.noalias() = V.H * G;
        Q.H.resize(nq, nq);
        Q.H.noalias() = G.transpose() * VG;
        // STT contraction, permuted from z = [x, u, w] order to q = [u, x, w] order.
        tmpq.H.setZero(nz, nz);
        for (int c = 0; c < nx; ++c)
          tmpq.H.noalias() += V.g[c] * P.stt.middleCols((static_cast<Eigen::Index>(k) * nx + c) * nz, nz);
        if (P.stage_cost) {
          tmpq.H += P.LH.middleCols(static_cast<Eigen::Index>(k) * nz, nz);
          const auto Lg = P.Lg.col(k);
          Q.g.segment(0, nu) += Lg.segment(nx, nu);
          Q.g.segment(nu, nx) += Lg.head(nx);
          Q.g.segment(nu + nx, nw) += Lg.tail(nw);
        }
        add_permuted(tmpq.H, nx, nu, nw, Q.H);

        lo = P.ulo.col(k) - a.u.col(k);
        hi = P.uhi.col(k) - a.u.col(k);
        lo = lo.cwiseMin(0.0);
        hi = hi.cwiseMax(0.0);
        if (!eliminate_block(Q, nu, false, &lo, &hi, uscale, delta, opt.max_feedback_gain, opt.bound_convex_gains, nc, el, V, er, ews,
                             P.no_feedback.col(k).data()))
          return false;
        P.ff.col(k) = el.A;
        er.radius_active = er.radius_active || el.nu > 0.0;
        P.fb.middleCols(static_cast<Eigen::Index>(k) * nr, nr) = el.K;
      }

      // Inter-phase subproblem (sec. 3.5.5-3.5.7) over
      // p = [x+, w+, lambda+, x-, w-, lambda-] -> s = [lambda+, w+, x-, w-, lambda-].
      const int nxm = i > 0 ? ph[static_cast<std::size_t>(i - 1)].d.nx : 0;
      const int nwm = i > 0 ? ph[static_cast<std::size_t>(i - 1)].d.nw : 0;
      const int ncm = i > 0 ? ph[static_cast<std::size_t>(i - 1)].d.nc : 0;
      const int nprev = nxm + nwm + ncm;
      const int np = nx + nw + nc + nprev;
      Quadratic C;
      C.resize(np);
      C.g.head(nr) = V.g;
      C.H.topLeftCorner(nr, nr) = V.H;
      if (i > 0) {
        // phi~_{i-1} over [x-, w-, x+, w+, lambda-] scattered into p (eq. 3.29).
        Quadratic T;
        augmented_terminal(i - 1, t[static_cast<std::size_t>(i - 1)].lambda, T);
        const int off_m = nx + nw + nc;  // start of x- in p
        // index map from T's variables to p's
        std::vector<int> map;
        for (int j = 0; j < nxm + nwm; ++j) map.push_back(off_m + j);  // x-, w-
        for (int j = 0; j < nx + nw; ++j) map.push_back(j);            // x+, w+
        for (int j = 0; j < ncm; ++j) map.push_back(off_m + nxm + nwm + j);  // lambda-
        for (std::size_t a1 = 0; a1 < map.size(); ++a1) {
          C.g[map[a1]] += T.g[static_cast<Eigen::Index>(a1)];
          for (std::size_t b1 = 0; b1 < map.size(); ++b1)
            C.H(map[a1], map[b1]) += T.H(static_cast<Eigen::Index>(a1), static_cast<Eigen::Index>(b1));
        }
      }
      // x+ = Gamma(w+) to second order (eq. 3.30-3.32): s -> p lift.
      const int ns = np - nx;
      MatrixXd Pm = MatrixXd::Zero(np, ns);
      // s order: [lambda+ (nc), w+ (nw), prev]
      Pm.block(0, nc, nx, nw) = P.gamma.jac;                 // x+ = Gamma_w dw+
      Pm.block(nx, nc, nw, nw).setIdentity();                // w+
      Pm.block(nx + nw, 0, nc, nc).setIdentity();            // lambda+
      Pm.block(nx + nw + nc, nc + nw, nprev, nprev).setIdentity();
      Quadratic S;
      S.g = Pm.transpose() * C.g;
      S.H = Pm.transpose() * C.H * Pm;
      for (int j = 0; j < nx; ++j) S.H.block(nc, nc, nw, nw) += C.g[j] * P.gamma.hess[static_cast<std::size_t>(j)];
      // Multiplier update as a maximizer (eq. 3.33-3.35).
      Quadratic R1;
      if (opt.update_multipliers && nc > 0) {
        // The multipliers' own radius (sec. 3.6 allows one per variable
        // block): at most multiplier_step_cap times the first-order
        // method-of-multipliers step 2 Sigma psi (see Options).
        double dl = delta;
        if (opt.multiplier_step_cap > 0.0) {
          const double mm = 2.0 * sigma[static_cast<std::size_t>(i)].cwiseProduct(P.psi.value).norm();
          dl = std::min(dl, std::max(opt.multiplier_step_cap * mm, opt.trust_region_min));
        }
        if (!eliminate_block(S, nc, true, nullptr, nullptr, nullptr, dl, opt.max_feedback_gain, opt.bound_convex_gains, 0, P.lam, R1, er, ews)) return false;
      } else {
        P.lam.A.setZero(nc);
        P.lam.K.setZero(nc, ns - nc);
        R1.g = S.g.tail(ns - nc);
        R1.H = S.H.bottomRightCorner(ns - nc, ns - nc);
      }
      // Parameter update (eq. 3.36-3.37) within the parameter bounds.
      VectorXd wlo = (P.wlo - a.w).cwiseMin(0.0), whi = (P.whi - a.w).cwiseMax(0.0);
      if (!eliminate_block(R1, nw, false, &wlo, &whi, &P.wscale, delta, opt.max_feedback_gain, opt.bound_convex_gains, ncm, P.par, V, er, ews))
        return false;
      er.radius_active = er.radius_active || (nw > 0 && P.par.nu > 0.0);
      if (nw == 0) {
        P.par.A.resize(0);
        P.par.K.resize(0, nprev);
      }
      // V now holds the model over [x-, w-, lambda-]: phase i-1's r at its last stage.
    }
    return std::isfinite(er.value) && std::isfinite(er.scale);
  }

  // Adds the z-ordered [x, u, w] matrix Z into the q-ordered [u, x, w, lambda] H.
  static void add_permuted(const MatrixXd& Z, int nx, int nu, int nw, MatrixXd& H) {
    // q index of z index: x_a -> nu + a, u_a -> a, w_a -> nu + nx + a.
    H.block(0, 0, nu, nu) += Z.block(nx, nx, nu, nu);
    H.block(nu, nu, nx, nx) += Z.block(0, 0, nx, nx);
    H.block(nu + nx, nu + nx, nw, nw) += Z.block(nx + nu, nx + nu, nw, nw);
    H.block(0, nu, nu, nx) += Z.block(nx, 0, nu, nx);
    H.block(nu, 0, nx, nu) += Z.block(0, nx, nx, nu);
    H.block(0, nu + nx, nu, nw) += Z.block(nx, nx + nu, nu, nw);
    H.block(nu + nx, 0, nw, nu) += Z.block(nx + nu, nx, nw, nu);
    H.block(nu, nu + nx, nx, nw) += Z.block(0, nx + nu, nx, nw);
    H.block(nu + nx, nu, nw, nx) += Z.block(nx + nu, 0, nw, nx);
  }

  int trial_clips = 0;  // controls the last forward pass clipped (PhaseData::clipped)

  // Forward pass with the feedback law (eq. 3.6, 3.15, 3.33, 3.36). Returns
  // false if a non-finite value appears (the trial is then rejected). Records
  // the controls it clips to their bounds (PhaseData::clipped, trial_clips).
  bool forward_pass(const Trajectory& nom, Trajectory& trial) {
    VectorXd prev_dx, prev_dw, prev_dl;  // deviations of the previous phase
    trial_clips = 0;
    for (auto& P : ph) P.clipped.setZero();
    VectorExpansion g0;
    for (int i = 0; i < M; ++i) {
      auto& P = ph[static_cast<std::size_t>(i)];
      const auto& a = nom[static_cast<std::size_t>(i)];
      auto& b = trial[static_cast<std::size_t>(i)];
      const int nx = P.d.nx, nu = P.d.nu, nw = P.d.nw, nc = P.d.nc, nr = P.nr;
      VectorXd prev(prev_dx.size() + prev_dw.size() + prev_dl.size());
      prev << prev_dx, prev_dw, prev_dl;
      VectorXd dw = P.par.A;
      if (nw > 0 && prev.size() > 0) dw.noalias() += P.par.K * prev;
      b.w = (a.w + dw).cwiseMax(P.wlo).cwiseMin(P.whi);
      dw = b.w - a.w;
      VectorXd lrest(nw + prev.size());
      lrest << dw, prev;
      VectorXd dl = P.lam.A;
      if (nc > 0 && lrest.size() > 0) dl.noalias() += P.lam.K * lrest;
      b.lambda = a.lambda + dl;
      prob.initial_state(i, b.w, g0, false);
      b.x.col(0) = g0.value;
      VectorXd rr(nr), xk(nx), uk(nu);
      rr.segment(nx, nw) = dw;
      rr.tail(nc) = dl;
      for (int k = 0; k < P.d.stages; ++k) {
        rr.head(nx) = b.x.col(k) - a.x.col(k);
        uk = a.u.col(k) + P.ff.col(k);
        uk.noalias() += P.fb.middleCols(static_cast<Eigen::Index>(k) * nr, nr) * rr;
        for (int j = 0; j < nu; ++j) {
          const double v = std::clamp(uk[j], P.ulo(j, k), P.uhi(j, k));
          if (v != uk[j]) {
            P.clipped(j, k) = 1;
            ++trial_clips;
          }
          uk[j] = v;
        }
        xk = b.x.col(k);
        prob.orient_idle_controls(i, k, xk, b.w, P.vx.col(k), uk);
        b.u.col(k) = uk;
        prob.transition(i, k, xk, uk, b.w, b.x.col(k + 1));
        if (!b.x.col(k + 1).allFinite()) return false;
      }
      prev_dx = b.x.col(P.d.stages) - a.x.col(P.d.stages);
      prev_dw = dw;
      prev_dl = dl;
    }
    return true;
  }

  Summary solve(Trajectory& traj, Observer* obs) {
    const auto t0 = Clock::now();
    Summary sum;
    if (obs) obs->on_start(prob, opt);
    if (static_cast<int>(traj.size()) != M) throw std::invalid_argument("trajectory has the wrong number of phases");
    for (int i = 0; i < M; ++i) {
      const auto& d = ph[static_cast<std::size_t>(i)].d;
      auto& a = traj[static_cast<std::size_t>(i)];
      if (a.u.rows() != d.nu || a.u.cols() != d.stages || a.w.size() != d.nw)
        throw std::invalid_argument("initial guess does not match the problem's dimensions");
      if (a.lambda.size() != d.nc) a.lambda.setZero(d.nc);
      const auto& P = ph[static_cast<std::size_t>(i)];
      a.u = a.u.cwiseMax(P.ulo).cwiseMin(P.uhi);
    }
    forward_simulate(prob, traj);
    CostParts cur;
    const auto finish = [&](Termination term, std::string msg) {
      sum.termination = term;
      sum.message = std::move(msg);
      sum.objective = cur.objective;
      sum.cost = cur.cost;
      sum.constraint_norm = cur.cnorm;
      sum.multipliers.clear();
      for (const auto& a : traj) sum.multipliers.push_back(a.lambda);
      sum.penalty = max_penalty();
      sum.sweep_threads = opt.threads > 0 ? opt.threads : std::max(sweep_threads, 1);
      sum.total_seconds = seconds_since(t0);
      if (obs) obs->on_finish(sum);
      return sum;
    };
    if (!evaluate(traj, cur, true)) return finish(Termination::NumericalFailure, "initial guess gives a non-finite cost");
    // A first iterate that meets the constraints (Options::warm_start_penalty).
    const auto below = [&] {
      for (const auto& s : sigma)
        if (s.size() > 0 && s.minCoeff() < opt.warm_start_penalty) return true;
      return false;
    };
    if (opt.warm_start_penalty > 0.0 && cur.cnorm <= 100.0 * opt.feasibility_tolerance && below()) {
      for (auto& s : sigma) s = s.cwiseMax(opt.warm_start_penalty);
      if (!evaluate(traj, cur, true)) return finish(Termination::NumericalFailure, "initial guess gives a non-finite cost");
    }

    Trajectory trial = traj;
    double delta = opt.trust_region_initial;
    bool need_stm = true;
    int stall = 0;
    // Penalty update (Options::penalty_growth): ||psi|| at the last check.
    double check_cnorm = cur.cnorm;
    int since_check = 0, checks_at_max = 0;
    int widenings = 0;  // consecutive radius widenings at a converged-looking iterate
    for (int it = 1; it <= opt.max_iterations; ++it) {
      if (opt.time_limit_s > 0 && seconds_since(t0) > opt.time_limit_s)
        return finish(Termination::TimeLimit, "time limit reached");
      if (obs && obs->should_stop()) return finish(Termination::Cancelled, "cancelled by the caller");
      sum.iterations = it;
      if (need_stm) {
        const auto ts = Clock::now();
        const bool ok = stm_sweep(traj);
        sum.stm_seconds += seconds_since(ts);
        if (!ok) return finish(Termination::NumericalFailure, "non-finite STM or STT at the nominal trajectory");
        evaluate(traj, cur, true);
        need_stm = false;
      }
      Reduction er;
      const auto tb = Clock::now();
      const bool bok = backward_sweep(traj, delta, er);
      sum.backward_seconds += seconds_since(tb);
      IterationInfo info;
      info.iteration = it;
      info.cost = cur.cost;
      info.objective = cur.objective;
      info.constraint_norm = cur.cnorm;
      info.trust_region = delta;
      info.penalty = max_penalty();
      if (!bok) {
        info.seconds = seconds_since(t0);
        if (obs) obs->on_iteration(info);
        if (delta <= opt.trust_region_min) return finish(Termination::NumericalFailure, "non-finite backward sweep");
        delta = std::max((1.0 - opt.trust_region_kappa) * delta, opt.trust_region_min);
        continue;
      }
      info.expected_reduction = er.value;
      // Convergence (sec. 3.7): feasible and no further expected reduction.
      // A small expected reduction says nothing when the trust region cut the
      // step: the radius is widened (a few times at most) before it counts.
      // (Earth-Mars with an anisotropic D stopped 1.2 g short at a small radius.)
      const bool stationary = cur.cnorm <= opt.feasibility_tolerance && er.scale <= opt.optimality_tolerance;
      if (stationary && er.radius_active && delta < opt.trust_region_max && widenings < 5) {
        ++widenings;
        delta = std::min(10.0 * delta, opt.trust_region_max);
        info.seconds = seconds_since(t0);
        if (obs) obs->on_iteration(info);
        continue;
      }
      if (stationary) {
        info.accepted = true;
        info.seconds = seconds_since(t0);
        if (obs) obs->on_iteration(info);
        return finish(Termination::Converged, "feasible and expected reduction below the optimality tolerance");
      }
      const auto tf = Clock::now();
      bool fok = forward_pass(traj, trial);
      CostParts tc;
      if (fok) fok = evaluate(trial, tc, false);
      sum.forward_seconds += seconds_since(tf);
      double rho = std::numeric_limits<double>::quiet_NaN();
      bool accept = false;
      if (fok) {
        const double dj = tc.cost - cur.cost;
        rho = dj / er.value;
        // eq. 3.39-3.40 with the model error measured against the size of
        // the predicted changes (see Reduction); rounding noise in J is
        // tolerated when every predicted change is at that level.
        const double noise = 1e-13 * std::max(1.0, std::abs(cur.cost));
        // A sweep whose predicted changes dwarf the cost itself has a broken
        // model (cancelling huge terms) and is rejected whatever dJ is.
        const bool sane = er.scale <= 1e3 * std::max(1.0, std::abs(cur.cost));
        // The model error is measured against |ER| (rho in [1 - eps, 1 + eps],
        // eq. 3.40), floored at a fraction of the predicted changes' total
        // size so that a step whose control decrease and multiplier increase
        // cancel is still judged (rho alone is then noise).
        const double ref = std::max(std::abs(er.value), opt.model_error_floor * er.scale);
        accept = sane && std::abs(dj - er.value) <= opt.trust_region_epsilon * ref + noise;
        // Feasibility guard: a trial that multiplies ||psi|| by more than
        // max_constraint_growth (above 100x the feasibility tolerance) is
        // rejected whatever its cost. The augmented Lagrangian can lower J by
        // moving psi against a too-large lambda, a runaway the model accepts.
        if (accept && opt.max_constraint_growth > 0.0 &&
            tc.cnorm > opt.max_constraint_growth * std::max(cur.cnorm, 100.0 * opt.feasibility_tolerance))
          accept = false;
      }
      // A trial rejected at the minimum radius in which the feedback drove controls
      // past their bounds (the feed-forward step stays in the box, so only feedback
      // does): the clip is a first-order change the model did not predict, and no
      // smaller radius is left to cure it; the feedback's size follows the state
      // deviations, not the radius. (Measured on a CRTBP Lyapunov cold start: a
      // throttle 2.6e-9 above 0 asked for -5.5e-8 at the radius 1e-10, rho -7, and
      // the solve stalled.) Those controls get no feedback gains for the rest of the
      // solve, and the sweep is repeated without counting a stalled iteration: the
      // model is then exact to first order for the law applied (see eliminate_block).
      // Each retry removes gains, so retries are finite. Only at the minimum radius:
      // above it the radius is left to deal with clipping (dropping the gains there,
      // flags cleared on acceptance, took Earth-Mars 361 iterations instead of 49).
      bool clip_retry = false;
      if (!accept && fok && trial_clips > 0 && delta <= opt.trust_region_min) {
        for (auto& P : ph) {
          const auto fresh = (P.clipped.array() > 0 && P.no_feedback.array() == 0).count();
          if (fresh > 0) clip_retry = true;
          P.no_feedback = P.no_feedback.cwiseMax(P.clipped);
        }
      }
      info.ratio = rho;
      info.accepted = accept;
      info.seconds = seconds_since(t0);
      if (obs) obs->on_iteration(info);
      if (accept) {
        std::swap(traj, trial);
        cur = tc;
        need_stm = true;
        ++sum.accepted_iterations;
        stall = 0;
        widenings = 0;
        delta = std::min((1.0 + opt.trust_region_kappa) * delta, opt.trust_region_max);
        if (opt.penalty_growth > 1.0 && ++since_check >= opt.penalty_check_iterations) {
          since_check = 0;
          if (cur.cnorm > opt.feasibility_tolerance && cur.cnorm > opt.penalty_decrease * check_cnorm) {
            if (raise_penalty()) {
              ++sum.penalty_updates;
              checks_at_max = 0;
            } else if (max_penalty() >= opt.penalty_max && cur.cnorm > std::sqrt(opt.feasibility_tolerance) &&
                       ++checks_at_max >= opt.infeasibility_checks) {
              return finish(Termination::LocallyInfeasible,
                            "||psi|| stopped decreasing at the largest penalty: the constraints look locally "
                            "infeasible (e.g. a time of flight too short for the thrust)");
            }
          } else {
            checks_at_max = 0;
          }
          check_cnorm = cur.cnorm;
        }
      } else if (!clip_retry) {
        if (delta <= opt.trust_region_min && ++stall >= opt.max_stall_iterations)
          return finish(Termination::Stalled, "no acceptable step at the minimum trust-region radius");
        delta = std::max((1.0 - opt.trust_region_kappa) * delta, opt.trust_region_min);
      }
    }
    return finish(Termination::IterationLimit, "iteration limit reached");
  }

  double max_penalty() const {
    double m = 0.0;
    for (const auto& s : sigma)
      if (s.size() > 0) m = std::max(m, s.maxCoeff());
    return m;
  }

  // Sigma <- min(penalty_growth Sigma, penalty_max); false if every entry was
  // at the maximum already. The cost of the nominal is re-evaluated with the
  // new Sigma before the next backward sweep (need_stm is set on acceptance).
  bool raise_penalty() {
    bool raised = false;
    for (auto& s : sigma)
      for (Eigen::Index c = 0; c < s.size(); ++c) {
        const double v = std::min(s[c] * opt.penalty_growth, opt.penalty_max);
        raised = raised || v > s[c];
        s[c] = v;
      }
    return raised;
  }

  std::size_t storage_bytes() const {
    std::size_t b = 0;
    for (const auto& P : ph) {
      b += sizeof(double) * static_cast<std::size_t>(P.stm.size() + P.stt.size() + P.ff.size() + P.fb.size() +
                                                     P.ulo.size() + P.uhi.size() + P.Lg.size() + P.LH.size() +
                                                     P.vx.size()) +
           static_cast<std::size_t>(P.clipped.size() + P.no_feedback.size());
    }
    return b;
  }
};

Solver::Solver(const Problem& problem, Options options) : impl_(std::make_unique<Impl>(problem, std::move(options))) {}
Solver::~Solver() = default;
Summary Solver::solve(Trajectory& traj, Observer* observer) { return impl_->solve(traj, observer); }
std::size_t Solver::storage_bytes() const { return impl_->storage_bytes(); }
std::size_t Solver::storage_bytes(const Problem& problem) {
  // Mirrors the allocations of Impl's constructor (stm, stt, ff, fb, vx, ulo, uhi, Lg, LH, the flags).
  std::size_t b = 0;
  for (int i = 0; i < problem.num_phases(); ++i) {
    const PhaseDims d = problem.dims(i);
    const std::size_t nz = static_cast<std::size_t>(d.nz()), nx = static_cast<std::size_t>(d.nx),
                      nu = static_cast<std::size_t>(d.nu), nr = static_cast<std::size_t>(d.nx + d.nw + d.nc),
                      N = static_cast<std::size_t>(d.stages);
    std::size_t per = nx * nz + nz * nx * nz + nu + nu * nr + nx + 2 * nu;
    if (problem.has_stage_cost(i)) per += nz + nz * nz;
    b += sizeof(double) * per * N + 2 * nu * N;  // and the clipped / no_feedback flags
  }
  return b;
}
int Solver::total_stages() const {
  int n = 0;
  for (const auto& P : impl_->ph) n += P.d.stages;
  return n;
}

// ---------------------------------------------------------------------------
// Iteration table

void TablePrinter::on_start(const Problem& problem, const Options& options) {
  int stages = 0;
  for (int i = 0; i < problem.num_phases(); ++i) stages += problem.dims(i).stages;
  char buf[256];
  std::snprintf(buf, sizeof buf, "DDP: %d phase(s), %d stages, feasibility tol %.1e, optimality tol %.1e\n",
                problem.num_phases(), stages, options.feasibility_tolerance, options.optimality_tolerance);
  os_ << buf;
  rows_ = 0;
}

void TablePrinter::on_iteration(const IterationInfo& r) {
  char buf[256];
  if (rows_ % header_every_ == 0) {
    std::snprintf(buf, sizeof buf, "%5s %16s %16s %10s %11s %10s %9s %9s\n", "iter", "cost", "objective", "||psi||",
                  "exp.red.", "rho", "radius", "time[s]");
    os_ << buf;
  }
  if (rows_ > 0 && r.penalty != last_penalty_) {
    std::snprintf(buf, sizeof buf, "      penalty raised to %.1e (||psi|| fell too slowly)\n", r.penalty);
    os_ << buf;
  }
  last_penalty_ = r.penalty;
  ++rows_;
  std::snprintf(buf, sizeof buf, "%5d %16.9e %16.9e %10.3e %11.3e %10.3e %9.2e %9.3f%s\n", r.iteration, r.cost,
                r.objective, r.constraint_norm, r.expected_reduction, r.ratio, r.trust_region, r.seconds,
                r.accepted ? "" : " r");
  os_ << buf << std::flush;  // rows appear as they happen, also in a redirected log
}

void TablePrinter::on_finish(const Summary& s) { os_ << s.brief_report() << "\n"; }

}  // namespace spiral::ddp
