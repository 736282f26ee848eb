// A forward-mode dual number x + eps dx, as a scalar Pinocchio's algorithms can run on: one
// RNEA pass on it gives the efforts and their derivative along (dq, dv) at once. Included
// before Pinocchio's headers, so that Eigen's NumTraits<Dual> is known where they are used.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>

struct Dual {
  double x, d;
  Dual() : x(0), d(0) {}
  Dual(double v) : x(v), d(0) {}  // NOLINT: implicit, as a scalar must be
  Dual(double v, double dv) : x(v), d(dv) {}
  Dual& operator+=(const Dual& o) { x += o.x; d += o.d; return *this; }
  Dual& operator-=(const Dual& o) { x -= o.x; d -= o.d; return *this; }
  Dual& operator*=(const Dual& o) { d = d * o.x + x * o.d; x *= o.x; return *this; }
  Dual& operator/=(const Dual& o) { d = (d * o.x - x * o.d) / (o.x * o.x); x /= o.x; return *this; }
  explicit operator double() const { return x; }
};
inline Dual operator+(Dual a, const Dual& b) { return a += b; }
inline Dual operator-(Dual a, const Dual& b) { return a -= b; }
inline Dual operator*(Dual a, const Dual& b) { return a *= b; }
inline Dual operator/(Dual a, const Dual& b) { return a /= b; }
inline Dual operator-(const Dual& a) { return Dual(-a.x, -a.d); }
inline Dual operator+(const Dual& a) { return a; }
inline bool operator<(const Dual& a, const Dual& b) { return a.x < b.x; }
inline bool operator>(const Dual& a, const Dual& b) { return a.x > b.x; }
inline bool operator<=(const Dual& a, const Dual& b) { return a.x <= b.x; }
inline bool operator>=(const Dual& a, const Dual& b) { return a.x >= b.x; }
inline bool operator==(const Dual& a, const Dual& b) { return a.x == b.x; }
inline bool operator!=(const Dual& a, const Dual& b) { return a.x != b.x; }
// The math functions Pinocchio's templates may call on a scalar (found by argument-dependent
// lookup); the derivative part follows the chain rule.
inline Dual sin(const Dual& a) { return Dual(std::sin(a.x), std::cos(a.x) * a.d); }
inline Dual cos(const Dual& a) { return Dual(std::cos(a.x), -std::sin(a.x) * a.d); }
inline Dual sqrt(const Dual& a) { const double s = std::sqrt(a.x); return Dual(s, a.d / (2 * s)); }
inline Dual abs(const Dual& a) { return a.x < 0 ? -a : a; }
inline Dual fabs(const Dual& a) { return abs(a); }
inline Dual atan2(const Dual& y, const Dual& x) { const double r = x.x * x.x + y.x * y.x; return Dual(std::atan2(y.x, x.x), (x.x * y.d - y.x * x.d) / r); }
inline Dual acos(const Dual& a) { return Dual(std::acos(a.x), -a.d / std::sqrt(1 - a.x * a.x)); }
inline Dual asin(const Dual& a) { return Dual(std::asin(a.x), a.d / std::sqrt(1 - a.x * a.x)); }
inline Dual exp(const Dual& a) { const double e = std::exp(a.x); return Dual(e, e * a.d); }
inline Dual log(const Dual& a) { return Dual(std::log(a.x), a.d / a.x); }
inline Dual pow(const Dual& a, const Dual& b) { const double p = std::pow(a.x, b.x); return Dual(p, p * (b.d * std::log(a.x) + b.x * a.d / a.x)); }
inline Dual max(const Dual& a, const Dual& b) { return a.x < b.x ? b : a; }
inline Dual min(const Dual& a, const Dual& b) { return a.x < b.x ? a : b; }
inline bool isfinite(const Dual& a) { return std::isfinite(a.x) && std::isfinite(a.d); }
inline bool isnan(const Dual& a) { return std::isnan(a.x); }
inline bool isinf(const Dual& a) { return std::isinf(a.x); }
inline Dual tan(const Dual& a) { const double t = std::tan(a.x); return Dual(t, (1 + t * t) * a.d); }
inline Dual atan(const Dual& a) { return Dual(std::atan(a.x), a.d / (1 + a.x * a.x)); }
inline Dual floor(const Dual& a) { return Dual(std::floor(a.x)); }

namespace std {
template <> class numeric_limits<Dual> : public numeric_limits<double> {
 public:
  static Dual epsilon() { return Dual(numeric_limits<double>::epsilon()); }
  static Dual min() { return Dual(numeric_limits<double>::min()); }
  static Dual max() { return Dual(numeric_limits<double>::max()); }
  static Dual lowest() { return Dual(numeric_limits<double>::lowest()); }
  static Dual infinity() { return Dual(numeric_limits<double>::infinity()); }
  static Dual quiet_NaN() { return Dual(numeric_limits<double>::quiet_NaN()); }
};
}  // namespace std

namespace Eigen {
template <> struct NumTraits<Dual> : NumTraits<double> {
  typedef Dual Real;
  typedef Dual NonInteger;
  typedef Dual Nested;
  typedef double Literal;
  enum { IsComplex = 0, IsInteger = 0, IsSigned = 1, RequireInitialization = 1, ReadCost = 1,
         AddCost = 2, MulCost = 3 };
  static inline Real epsilon() { return Dual(NumTraits<double>::epsilon()); }
  static inline Real dummy_precision() { return Dual(NumTraits<double>::dummy_precision()); }
  static inline Real highest() { return Dual(NumTraits<double>::highest()); }
  static inline Real lowest() { return Dual(NumTraits<double>::lowest()); }
  static inline int digits10() { return NumTraits<double>::digits10(); }
};
template <typename BinOp> struct ScalarBinaryOpTraits<Dual, double, BinOp> { typedef Dual ReturnType; };
template <typename BinOp> struct ScalarBinaryOpTraits<double, Dual, BinOp> { typedef Dual ReturnType; };
}  // namespace Eigen
