#include "spiral/mbh/distributions.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace spiral::mbh {

StepDistribution step_distribution(std::string_view name) {
  if (name == "pareto") return StepDistribution::Pareto;
  if (name == "cauchy") return StepDistribution::Cauchy;
  if (name == "uniform") return StepDistribution::Uniform;
  throw std::invalid_argument("unknown step distribution '" + std::string(name) + "'");
}

double uniform01(Rng& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

double sample_pareto(Rng& rng, double alpha) {
  if (!(alpha > 0.0) || !std::isfinite(alpha))
    throw std::invalid_argument("sample_pareto: alpha must be finite and > 0");
  // Inverse CDF; 1 - U lies in (0, 1] so the result is finite and >= 1.
  return std::pow(1.0 - uniform01(rng), -1.0 / alpha);
}

double sample_cauchy(Rng& rng) {
  return std::tan(std::numbers::pi * (uniform01(rng) - 0.5));
}

double random_sign(Rng& rng) { return uniform01(rng) < 0.5 ? -1.0 : 1.0; }

double sample_step_magnitude(Rng& rng, StepDistribution kind, double pareto_alpha) {
  switch (kind) {
    case StepDistribution::Pareto: return sample_pareto(rng, pareto_alpha) - 1.0;
    case StepDistribution::Cauchy: return std::abs(sample_cauchy(rng));
    case StepDistribution::Uniform: return uniform01(rng);
  }
  throw std::invalid_argument("sample_step_magnitude: unknown distribution");
}

double clip(double x, double lo, double hi) { return std::min(std::max(x, lo), hi); }

double synodic_period(double period_a, double period_b) {
  if (!(period_a > 0.0) || !(period_b > 0.0) || !std::isfinite(period_a) ||
      !std::isfinite(period_b))
    throw std::invalid_argument("synodic_period: periods must be finite and > 0");
  const double d = std::abs(1.0 / period_a - 1.0 / period_b);
  if (d == 0.0) return std::numeric_limits<double>::infinity();
  return 1.0 / d;
}

}  // namespace spiral::mbh
