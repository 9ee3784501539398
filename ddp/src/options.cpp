// Validation of spiral::ddp::Options and the human-readable pieces of a Summary.
// Depends on the standard library only (the solver library links Eigen and OpenMP).
#include "spiral/ddp/options.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <string>

namespace spiral::ddp {
namespace {

// Shortest decimal text that reads back as the same double ("0.1", "1e-10", "nan").
std::string num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

std::string num(int v) { return std::to_string(v); }

// Messages have the form "<option> = <value>: <reason>"; the config layer relies on the
// option name coming first and on the first ": " after " = " ending the value.
std::string bad(const char* name, const std::string& value, const std::string& reason) {
  return std::string(name) + " = " + value + ": " + reason;
}

std::string list_text(const std::vector<double>& p) {
  std::string s = "[";
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (i) s += ", ";
    s += num(p[i]);
  }
  return s + "]";
}

}  // namespace

std::string Options::validate() const {
  if (max_iterations < 1) return bad("max_iterations", num(max_iterations), "must be at least 1");
  if (!std::isfinite(time_limit_s) || time_limit_s < 0.0)
    return bad("time_limit_s", num(time_limit_s), "must be finite and non-negative (0: no limit)");
  if (!std::isfinite(feasibility_tolerance) || !(feasibility_tolerance > 0.0))
    return bad("feasibility_tolerance", num(feasibility_tolerance), "must be finite and positive");
  if (!std::isfinite(optimality_tolerance) || !(optimality_tolerance > 0.0))
    return bad("optimality_tolerance", num(optimality_tolerance), "must be finite and positive");
  if (!std::isfinite(trust_region_min) || !(trust_region_min > 0.0))
    return bad("trust_region_min", num(trust_region_min), "must be finite and positive");
  if (!std::isfinite(trust_region_initial) || !(trust_region_initial >= trust_region_min))
    return bad("trust_region_initial", num(trust_region_initial),
               "must be finite and at least trust_region_min (" + num(trust_region_min) + ")");
  if (!std::isfinite(trust_region_max) || !(trust_region_max >= trust_region_initial))
    return bad("trust_region_max", num(trust_region_max),
               "must be finite and at least trust_region_initial (" + num(trust_region_initial) +
                   ")");
  if (!(trust_region_kappa > 0.0 && trust_region_kappa < 1.0))
    return bad("trust_region_kappa", num(trust_region_kappa), "must be in (0, 1)");
  if (!(trust_region_epsilon > 0.0 && trust_region_epsilon < 1.0))
    return bad("trust_region_epsilon", num(trust_region_epsilon), "must be in (0, 1)");
  if (penalty.empty()) return bad("penalty", "[]", "must have at least one entry");
  for (std::size_t i = 0; i < penalty.size(); ++i)
    if (!std::isfinite(penalty[i]) || penalty[i] < 0.0)
      return bad("penalty", penalty.size() == 1 ? num(penalty[0]) : list_text(penalty),
                 (penalty.size() == 1 ? std::string("must be")
                                      : "entry " + std::to_string(i) + " (" + num(penalty[i]) +
                                            ") must be") +
                     " finite and non-negative");
  if (!(penalty_growth >= 1.0) || !std::isfinite(penalty_growth))
    return bad("penalty_growth", num(penalty_growth), "must be finite and at least 1 (1: constant penalty)");
  for (double p : penalty)
    if (!(penalty_max >= p) || !std::isfinite(penalty_max))
      return bad("penalty_max", num(penalty_max), "must be finite and at least every penalty entry (" + num(p) + ")");
  if (!std::isfinite(warm_start_penalty) || warm_start_penalty < 0.0 || warm_start_penalty > penalty_max)
    return bad("warm_start_penalty", num(warm_start_penalty),
               "must be 0 (off) or positive, at most penalty_max (" + num(penalty_max) + ")");
  if (!(penalty_decrease > 0.0 && penalty_decrease < 1.0))
    return bad("penalty_decrease", num(penalty_decrease), "must be in (0, 1)");
  if (penalty_check_iterations < 1)
    return bad("penalty_check_iterations", num(penalty_check_iterations), "must be at least 1");
  if (infeasibility_checks < 1)
    return bad("infeasibility_checks", num(infeasibility_checks), "must be at least 1");
  for (std::size_t i = 0; i < control_scaling.size(); ++i)
    if (!(control_scaling[i] > 0.0) || !std::isfinite(control_scaling[i]))
      return bad("control_scaling", list_text(control_scaling),
                 "entry " + std::to_string(i) + " (" + num(control_scaling[i]) + ") must be finite and positive");
  if (threads < 0) return bad("threads", num(threads), "must be non-negative (0: chosen from the problem size)");
  if (max_threads < 0) return bad("max_threads", num(max_threads), "must be non-negative (0: all)");
  if (!(parallel_work_per_thread_s >= 0.0) || !std::isfinite(parallel_work_per_thread_s))
    return bad("parallel_work_per_thread_s", num(parallel_work_per_thread_s), "must be finite and non-negative");
  if (!(max_feedback_gain >= 0.0) || !std::isfinite(max_feedback_gain))
    return bad("max_feedback_gain", num(max_feedback_gain), "must be finite and non-negative");
  if (!(multiplier_step_cap >= 0.0) || !std::isfinite(multiplier_step_cap))
    return bad("multiplier_step_cap", num(multiplier_step_cap), "must be finite and non-negative (0: no cap)");
  if (!(model_error_floor >= 0.0 && model_error_floor <= 1.0))
    return bad("model_error_floor", num(model_error_floor), "must be in [0, 1]");
  if (!(max_constraint_growth == 0.0 || max_constraint_growth > 1.0) || !std::isfinite(max_constraint_growth))
    return bad("max_constraint_growth", num(max_constraint_growth), "must be 0 (off) or above 1");
  if (max_stall_iterations < 1)
    return bad("max_stall_iterations", num(max_stall_iterations), "must be at least 1");
  return {};
}

const char* to_string(Termination t) {
  switch (t) {
    case Termination::Converged: return "converged";
    case Termination::IterationLimit: return "iteration_limit";
    case Termination::TimeLimit: return "time_limit";
    case Termination::Stalled: return "stalled";
    case Termination::NumericalFailure: return "numerical_failure";
    case Termination::LocallyInfeasible: return "locally_infeasible";
    case Termination::Cancelled: return "cancelled";
  }
  return "unknown";
}

std::string Summary::brief_report() const {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "DDP %s after %d iterations (%d accepted): objective %.10g, cost %.10g, "
                "||psi|| %.3e, penalty %.0e, %.3f s (STM %.3f s on %d thread(s), backward %.3f s, "
                "forward %.3f s)",
                to_string(termination), iterations, accepted_iterations, objective, cost,
                constraint_norm, penalty, total_seconds, stm_seconds, sweep_threads, backward_seconds,
                forward_seconds);
  std::string s = buf;
  if (!message.empty()) s += ": " + message;
  return s;
}

Options resumed_options(const Options& options, const Summary& last) {
  Options o = options;
  o.warm_start_penalty = std::clamp(last.penalty, options.warm_start_penalty, options.penalty_max);
  return o;
}

}  // namespace spiral::ddp
