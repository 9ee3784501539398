// Second-order forward-mode automatic differentiation with a fixed number of
// seeds. A Dual2<N> carries a value, its gradient and its (symmetric) Hessian
// with respect to N independent variables. Dynamics are written once as
// templates on the scalar type and evaluated with double for the forward pass
// and with Dual2 for the dynamics matrix and tensor A^{i,a}, A^{i,ab}
// (thesis eq. 3.23). Every model's derivatives are still checked against
// finite differences in tests/derivatives_test.cpp.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace spiral::ad {

template <int N>
struct Dual2 {
  using Grad = Eigen::Matrix<double, N, 1>;
  using Hess = Eigen::Matrix<double, N, N>;
  double v = 0.0;
  Grad g = Grad::Zero();
  Hess h = Hess::Zero();

  Dual2() = default;
  Dual2(double value) : v(value) {}  // NOLINT: implicit constants are the point
  static Dual2 variable(double value, int index) {
    Dual2 d(value);
    d.g[index] = 1.0;
    return d;
  }

  Dual2& operator+=(const Dual2& b) { v += b.v; g += b.g; h += b.h; return *this; }
  Dual2& operator-=(const Dual2& b) { v -= b.v; g -= b.g; h -= b.h; return *this; }
  Dual2& operator*=(const Dual2& b) { *this = *this * b; return *this; }
  Dual2& operator/=(const Dual2& b) { *this = *this / b; return *this; }
  Dual2& operator+=(double b) { v += b; return *this; }
  Dual2& operator-=(double b) { v -= b; return *this; }
  Dual2& operator*=(double b) { v *= b; g *= b; h *= b; return *this; }
  Dual2& operator/=(double b) { return *this *= (1.0 / b); }

  friend Dual2 operator-(const Dual2& a) { Dual2 r; r.v = -a.v; r.g = -a.g; r.h = -a.h; return r; }
  friend Dual2 operator+(Dual2 a, const Dual2& b) { return a += b; }
  friend Dual2 operator-(Dual2 a, const Dual2& b) { return a -= b; }
  friend Dual2 operator+(Dual2 a, double b) { return a += b; }
  friend Dual2 operator+(double b, Dual2 a) { return a += b; }
  friend Dual2 operator-(Dual2 a, double b) { return a -= b; }
  friend Dual2 operator-(double b, const Dual2& a) { Dual2 r = -a; r.v += b; return r; }
  friend Dual2 operator*(Dual2 a, double b) { return a *= b; }
  friend Dual2 operator*(double b, Dual2 a) { return a *= b; }
  friend Dual2 operator/(Dual2 a, double b) { return a /= b; }
  friend Dual2 operator*(const Dual2& a, const Dual2& b) {
    Dual2 r;
    r.v = a.v * b.v;
    r.g.noalias() = a.v * b.g + b.v * a.g;
    r.h.noalias() = a.v * b.h + b.v * a.h + a.g * b.g.transpose() + b.g * a.g.transpose();
    return r;
  }
  friend Dual2 operator/(const Dual2& a, const Dual2& b) { return a * reciprocal(b); }
  friend Dual2 operator/(double a, const Dual2& b) { return a * reciprocal(b); }

  // f(a) given f, f', f'' at a.v: the chain rule to second order.
  static Dual2 chain(const Dual2& a, double f, double df, double d2f) {
    Dual2 r;
    r.v = f;
    r.g.noalias() = df * a.g;
    r.h.noalias() = df * a.h + d2f * a.g * a.g.transpose();
    return r;
  }
  friend Dual2 reciprocal(const Dual2& a) {
    const double i = 1.0 / a.v;
    return chain(a, i, -i * i, 2.0 * i * i * i);
  }
};

template <int N> Dual2<N> sqrt(const Dual2<N>& a) {
  const double s = std::sqrt(a.v);
  return Dual2<N>::chain(a, s, 0.5 / s, -0.25 / (s * a.v));
}
// a^p for a real exponent p.
template <int N> Dual2<N> pow(const Dual2<N>& a, double p) {
  const double f = std::pow(a.v, p);
  return Dual2<N>::chain(a, f, p * f / a.v, p * (p - 1.0) * f / (a.v * a.v));
}
template <int N> Dual2<N> sin(const Dual2<N>& a) {
  const double s = std::sin(a.v), c = std::cos(a.v);
  return Dual2<N>::chain(a, s, c, -s);
}
template <int N> Dual2<N> cos(const Dual2<N>& a) {
  const double s = std::sin(a.v), c = std::cos(a.v);
  return Dual2<N>::chain(a, c, -s, -c);
}
template <int N> Dual2<N> exp(const Dual2<N>& a) {
  const double e = std::exp(a.v);
  return Dual2<N>::chain(a, e, e, e);
}
template <int N> Dual2<N> log(const Dual2<N>& a) {
  return Dual2<N>::chain(a, std::log(a.v), 1.0 / a.v, -1.0 / (a.v * a.v));
}
// Value of a double or a Dual2, for code templated on the scalar type.
inline double value(double x) { return x; }
// The value of any scalar of the models (double, Dual2, jet::SymJet2) without
// overload resolution between namespaces (an unqualified value(x) is
// ambiguous for SymJet2 when both ad::value and jet::value are visible).
template <class T>
double primal(const T& a) {
  if constexpr (requires { a.val(); }) return a.val();
  else if constexpr (requires { a.v; }) return a.v;
  else return static_cast<double>(a);
}
template <int N> double value(const Dual2<N>& x) { return x.v; }

}  // namespace spiral::ad
