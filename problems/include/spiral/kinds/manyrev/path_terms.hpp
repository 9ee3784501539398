// The many-revolution kind's configurable stage terms: the path inequality constraints
// of [path_constraints] (thesis eq. 6.2-6.4) on the osculating orbit of every stage,
// each a penalty c g^2 with g in DU (phase/stage_terms.hpp). Their settings, their keys
// and checks (path_terms.cpp), and how they join a problem's stage cost, in one place:
// a new configurable term is its class in phase/stage_terms.hpp, its fields and its
// line in add_path_terms here, and its keys in path_terms.cpp.
#pragma once

#include <spiral/astro/units.hpp>
#include <spiral/io/config.hpp>
#include <spiral/dynamics/geocentric.hpp>
#include <spiral/phase/eclipse_duration_term.hpp>
#include <spiral/phase/stage_terms.hpp>

#include <vector>

namespace spiral::problems {

struct PathConstraints {
  // r_per >= periapsis_min_km and r_apo <= apoapsis_max_km; a weight of 0 (the default)
  // leaves the bound out.
  double periapsis_min_km = 0.0, periapsis_weight = 0.0;
  double apoapsis_max_km = 0.0, apoapsis_weight = 0.0;
  // Delta t_eclipse <= eclipse_duration_max_min (eq. 6.6), cylindrical shadow, on either
  // state (phase/eclipse_duration_term.hpp); c weighs g^2 with g in the time unit.
  double eclipse_duration_max_min = 0.0, eclipse_duration_weight = 0.0;
  EclipseStages eclipse_stages = EclipseStages::in_shadow;
  // Penalty continuation (PenaltyWeightControl): the factors s of successive solves with
  // every weight above scaled to s c, increasing to 1; each solve starts from the last.
  // [path_constraints] continuation. Empty (not written): one solve at the weights
  // given, except that `spiral solve` uses kPenaltyContinuation for a first iterate it
  // builds itself (not for one read from a solution file, already near an optimum).
  std::vector<double> continuation;
  [[nodiscard]] bool eclipse_duration() const { return eclipse_duration_weight > 0.0; }
  [[nodiscard]] bool apsis() const { return periapsis_weight > 0.0 || apoapsis_weight > 0.0; }
  [[nodiscard]] bool any() const { return apsis() || eclipse_duration(); }
  void validate() const;  // std::invalid_argument naming the field
};

// [path_constraints]: each bound with its weight; the weight defaults to 1e6 for the
// periapsis and 1e3 for the apoapsis (sec. 6.1: c_0 = 1e6, c_1 = 1e3) and for the eclipse
// duration (sec. 6.2.6: c = 1000).
inline const std::vector<double> kPenaltyContinuation = {0.01, 0.1, 1.0};
void read_path_constraints(const ConfigReader& table, PathConstraints& pc);

// The active terms, for a problem of gravitational parameter `mu` in `units`, with the
// central body's radius and the Sun of `pert` (nondimensional); the handles of their
// weights are appended to `weights`.
template <class Model>
void add_path_terms(const PathConstraints& pc, double mu, const Units& units, const geo::Perturbations& pert,
                    ManyRevStageCost& cost, std::vector<PenaltyWeightControl*>& weights) {
  if (pc.eclipse_duration())
    weights.push_back(&cost.add<EclipseDurationTerm<Model>>(pert.sun_orbit, pert.r_earth, mu, units.tu_s / 60.0,
                                                            pc.eclipse_duration_max_min, pc.eclipse_duration_weight,
                                                            pc.eclipse_stages));
  if (pc.periapsis_weight > 0.0)
    weights.push_back(&cost.add<ApsisPenaltyTerm<Model>>(Apsis::periapsis_min, mu,
                                                         units.length_nd(pc.periapsis_min_km), pc.periapsis_weight));
  if (pc.apoapsis_weight > 0.0)
    weights.push_back(&cost.add<ApsisPenaltyTerm<Model>>(Apsis::apoapsis_max, mu,
                                                         units.length_nd(pc.apoapsis_max_km), pc.apoapsis_weight));
}

}  // namespace spiral::problems
