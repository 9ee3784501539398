// Penumbra terminator detection and mesh adjustment for eclipsed many-revolution
// transfers (thesis sec. 5.4-5.5). A fixed mesh steps over the eclipse entry and exit
// points: a stage that straddles the penumbra terminator thrusts on into the shadow or
// stays dark into the sunlight, as far as its single RK8 step resolves the logistic
// sunlight fraction. On a converged trajectory the terminator crossings are found along
// each stage's own transition; stages are inserted there, the stages from each entry to
// its exit are forced to coast (T_max = 0: the throttle is bounded to 0), and the
// problem is re-solved from the previous solution. Repeating moves the inserted points
// to the new solution's crossings (Table 5.3).
//
// The terminator is the outer boundary of the penumbra, aD = aSR + aBR (eq. 5.7), of the
// conical geometry (eclipse.hpp), whatever the smoothing (c_s, c_t). A mesh point is
// also put where the logistic's argument y = c_s [aD - c_t (aSR + aBR)] crosses
// kSunlitBand = 8 (gamma_L = 0.99966) on the sunlit side: between it and the terminator
// the thrust available ramps from gamma_L(terminator) to 1, and a stage of its own
// resolves that ramp, which one RK8 step over a whole stage does not (measured on a
// 20-revolution LEO raise, MEE60: terminators alone leave ||psi|| 1.8e-7 on
// re-integration, with the band edges 2e-8 or less; before any update 3.2e-5). The thesis locates
// it with an analytic Kepler-arc approximation (eq. 5.15-5.19); here it is a bracketed
// root of the margin aD - (aSR + aBR) along the stage's RK8 map (the same dynamics the
// solve integrates), to 1e-12 of the stage.
#pragma once

#include <spiral/kinds/manyrev/manyrev.hpp>

#include <vector>

namespace spiral::problems {

inline constexpr double kSunlitBand = 8.0;

struct PenumbraCrossing {
  double tau = 0.0;        // the independent variable at the crossing (< 0 backward in time)
  bool entry = false;      // towards the shadow along the stages (else towards the sunlight);
                           // backward in time the stages run back in time
  bool terminator = true;  // the penumbra's boundary (else the sunlit edge of the logistic's band)
  int stage = 0;           // the stage of the trajectory it was found in
};

// aD - (aSR + aBR) in radians at a state of p (eq. 5.4-5.7): positive in sunlight.
double penumbra_margin(const ManyRevProblem& p, const ManyRevProblem::State& x);

// The crossings along a trajectory of p, in stage order (of |tau|): each stage is sampled at
// `samples` equal sub-intervals (so that an eclipse shorter than a stage is not missed)
// and every sign change is bracketed and refined. Requires p's eclipse model.
std::vector<PenumbraCrossing> find_penumbra_crossings(const ManyRevProblem& p, const ddp::PhaseTrajectory& t,
                                                      int samples = 4);

// `base` (its uniform mesh: the refined mesh is rebuilt from it each time) with a mesh
// point at every crossing, and the stages between each entry and the following exit
// forced to coast; a trajectory starting or ending in the shadow coasts from 0 or to
// the end. A crossing within `snap` (a fraction of the uniform spacing) of a mesh point
// moves that point instead of making a sliver stage.
ManyRevSpec eclipse_refined_spec(const ManyRevSpec& base, const std::vector<PenumbraCrossing>& crossings,
                                 double snap = 1e-3);

// One mesh update (sec. 5.5): the crossings of (p, t), the refined problem, the
// previous solution resampled onto it as the first iterate, and the fuel-optimal
// re-solve. `base` is the spec with the uniform mesh.
struct EclipseMeshUpdate {
  std::unique_ptr<ManyRevProblem> problem;
  ddp::Trajectory trajectory;
  ddp::Summary summary;
  int crossings = 0, coast_stages = 0;
};
EclipseMeshUpdate update_eclipse_mesh(const ManyRevSpec& base, const ManyRevProblem& p, const ddp::PhaseTrajectory& t,
                                      const ddp::Options& options, ddp::Observer* observer = nullptr);

}  // namespace spiral::problems
