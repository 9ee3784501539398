// Scalar helpers written once for double, ad::Dual2 and jet::SymJet2: the right-hand
// sides use them so that unary functions (powers, squares, sin/cos, functions of time)
// are one chain-rule step each for the jets (see dynamics/geocentric.hpp, "Cost model").
#pragma once

#include <spiral/dynamics/dual2.hpp>

#include <cmath>
#include <concepts>
#include <type_traits>

namespace spiral::problems::scalar {

template <class T>
inline constexpr bool is_double_v = std::is_same_v<T, double>;

template <class T>
concept HasChain = requires(const T& a) {
  { T::chain(a, 0.0, 0.0, 0.0) } -> std::convertible_to<T>;
};

// Value of a scalar without relying on unqualified `value` lookup (the
// ad::value overload for SymJet2 in rk8.hpp and jet::value found by ADL
// would be ambiguous after `using ad::value`).
template <class T>
inline double val(const T& a) {
  if constexpr (is_double_v<T>)
    return a;
  else if constexpr (requires { a.val(); })
    return a.val();
  else if constexpr (requires { a.v; })
    return a.v;
  else {
    using ad::value;
    return value(a);
  }
}

// x^e for x > 0 and the exponents used here, by sqrt and products (the
// branches fold at compile time after inlining); std::pow otherwise.
inline double pow_d(double x, double e) {
  if (e == 1.0) return x;
  if (e == -1.0) return 1.0 / x;
  if (e == 2.0) return x * x;
  if (e == 0.5) return std::sqrt(x);
  if (e == -0.5) return 1.0 / std::sqrt(x);
  if (e == 1.5) return x * std::sqrt(x);
  if (e == -1.5) return 1.0 / (x * std::sqrt(x));
  if (e == -2.0) return 1.0 / (x * x);
  if (e == -2.5) return 1.0 / (x * x * std::sqrt(x));
  if (e == -3.5) return 1.0 / (x * x * x * std::sqrt(x));
  if (e == -4.0) { const double i2 = 1.0 / (x * x); return i2 * i2; }
  if (e == -5.0) { const double i = 1.0 / x, i2 = i * i; return i2 * i2 * i; }
  if (e == -6.0) { const double i = 1.0 / x, i3 = i * i * i; return i3 * i3; }
  return std::pow(x, e);
}

// a^e (a > 0): one chain step for jets.
template <class T>
inline T rpow(const T& a, double e) {
  if constexpr (is_double_v<T>) {
    return pow_d(a, e);
  } else if constexpr (HasChain<T>) {
    const double x = val(a), f = pow_d(x, e), ix = 1.0 / x;
    return T::chain(a, f, e * f * ix, e * (e - 1.0) * f * ix * ix);
  } else {
    using std::pow;
    return pow(a, e);
  }
}

// a^2 as one chain step (half a product), valid at a = 0.
template <class T>
inline T sq(const T& a) {
  if constexpr (is_double_v<T>) {
    return a * a;
  } else if constexpr (HasChain<T>) {
    const double x = val(a);
    return T::chain(a, x * x, 2.0 * x, 2.0);
  } else {
    return a * a;
  }
}

// sin and cos of one argument: two libm calls for both jets.
template <class T>
inline void sincos(const T& a, T& s, T& c) {
  if constexpr (is_double_v<T>) {
    s = std::sin(a);
    c = std::cos(a);
  } else if constexpr (HasChain<T>) {
    const double x = val(a), sx = std::sin(x), cx = std::cos(x);
    s = T::chain(a, sx, cx, -sx);
    c = T::chain(a, cx, -sx, -cx);
  } else {
    using std::cos;
    using std::sin;
    s = sin(a);
    c = cos(a);
  }
}

// F(t) for a function known by its value and first two derivatives at
// value(t): F(value(t) + d) = f0 + f1 d + f2 d^2/2 + O(d^3) with d = t -
// value(t) a jet of value 0, so value, gradient and Hessian of F(t) are
// exact. For jets this expansion is one chain step (identical result).
template <class T>
inline T time_function(const T& t, double f0, double f1, double f2) {
  if constexpr (is_double_v<T>) {
    return T(f0);
  } else if constexpr (HasChain<T>) {
    return T::chain(t, f0, f1, f2);
  } else {
    const T d = t - val(t);
    return f0 + f1 * d + (0.5 * f2) * (d * d);
  }
}

// Inverse trigonometric functions over T: for jets one chain step on the value and the
// first two derivatives (time_function is exactly that), for double the std function.
// atan(z), asin(z) and acos(z) (|z| < 1 for the latter two).
template <class T>
inline T atan_t(const T& z) {
  if constexpr (is_double_v<T>) return std::atan(z);
  const double x = val(z), w = 1.0 / (1.0 + x * x);
  return time_function(z, std::atan(x), w, -2.0 * x * w * w);
}
template <class T>
inline T asin_t(const T& z) {
  if constexpr (is_double_v<T>) return std::asin(z);
  const double x = val(z), w = 1.0 / (1.0 - x * x), s = std::sqrt(w);
  return time_function(z, std::asin(x), s, x * w * s);
}
template <class T>
inline T acos_t(const T& z) {
  if constexpr (is_double_v<T>) return std::acos(z);
  const double x = val(z), w = 1.0 / (1.0 - x * x), s = std::sqrt(w);
  return time_function(z, std::acos(x), -s, -x * w * s);
}
// atan2(y, x) over T: theta0 = atan2 of the values plus atan of the angle from theta0, a
// ratio of value 0 (the pair rotated by -theta0), so no branch cut is crossed.
template <class T>
inline T atan2_t(const T& y, const T& x) {
  if constexpr (is_double_v<T>) {
    return std::atan2(y, x);
  } else {
    const double y0 = val(y), x0 = val(x);
    const double th0 = std::atan2(y0, x0);
    const T num = x0 * y - y0 * x, den = x0 * x + y0 * y;
    return th0 + atan_t(num / den);
  }
}

}  // namespace spiral::problems::scalar
