// Random step distributions for monotonic basin hopping (thesis sec. 3.9.2,
// Algorithm 1: "generate x' by randomly perturbing x_current"; long-tailed
// Cauchy / Pareto steps as suggested by Englander & Englander, ref. [71]).
//
// All samplers take the engine by reference so that the caller (the MBH
// coordinating thread) owns the only random stream.
#pragma once

#include <boost/random/mersenne_twister.hpp>

#include <cstdint>
#include <string_view>

namespace spiral::mbh {

using Rng = boost::random::mt19937_64;

enum class StepDistribution { Pareto, Cauchy, Uniform };
// "pareto", "cauchy" or "uniform" (the configs' names); std::invalid_argument otherwise.
StepDistribution step_distribution(std::string_view name);

// Uniform in [0, 1): top 53 bits of one 64-bit engine output (exactly one
// engine call per sample, so draw sequences are easy to reason about).
double uniform01(Rng& rng);

// Standard Pareto with x_m = 1 and tail index alpha > 0:
// X = (1 - U)^(-1/alpha) >= 1, so P(X > t) = t^(-alpha) for t >= 1.
double sample_pareto(Rng& rng, double alpha);

// Standard Cauchy (location 0, scale 1): tan(pi (U - 1/2)).
double sample_cauchy(Rng& rng);

// -1 or +1 with equal probability.
double random_sign(Rng& rng);

// Non-negative step magnitude m of the given kind:
//   Pareto : X - 1, X ~ Pareto(alpha)   (EMTG style, m in [0, inf))
//   Cauchy : |C|,   C ~ Cauchy(0, 1)
//   Uniform: U,     U ~ U[0, 1)
// The MBH step is  step_i = scale_i * sign * m  with sign = random_sign()
// (or +1 when random signs are disabled).
double sample_step_magnitude(Rng& rng, StepDistribution kind, double pareto_alpha);

// Clamp to [lo, hi] (no-op for infinite bounds).
double clip(double x, double lo, double hi);

// Synodic period of two periodic motions: 1 / |1/Pa - 1/Pb|.
// Returns +infinity when Pa == Pb. Throws std::invalid_argument when a period
// is not finite and positive.
double synodic_period(double period_a, double period_b);

}  // namespace spiral::mbh
