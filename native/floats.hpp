// Floats as text, the same characters as Python's repr and as pydantic's JSON serializer,
// from one source of digits.
//
// std::to_chars (libstdc++: Ryu) gives the shortest digits that read back as the same double,
// the nearest to the value among the shortest, as Python's dtoa and Rust's ryu (pydantic-core's)
// do; only the layout differs, done here. `decpt` is the decimal point's
// place after the first digit (1 for 1.5, 0 for 0.15, -2 for 0.0015).
//
// - repr (PyOS_double_to_string(x, 'r', 0, Py_DTSF_ADD_DOT_0)): positional when
//   -4 < decpt <= 16, else d[.ddd]e±XX with at least two exponent digits; a whole number
//   ends in ".0"; nan, inf, -inf.
// - JSON (pydantic-core's: ryu's layout with a sign on every exponent): positional when
//   -5 < decpt <= 16, else d[.ddd]e±X with no padding; a whole number ends in ".0"; non-finite values as pydantic's ser_json_inf_nan="strings" writes them:
//   "NaN", "Infinity", "-Infinity" (quoted).
#pragma once

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <string>

namespace floats {

struct Digits {
  bool negative = false;
  char digits[24];
  int count = 0;
  int decpt = 0;
};

inline Digits shortest(double x) {
  Digits d;
  char buf[40];
  const auto res = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific);
  const char* p = buf;
  const char* const end = res.ptr;
  if (*p == '-') {
    d.negative = true;
    ++p;
  }
  for (; p < end && *p != 'e'; ++p) {
    if (*p != '.') d.digits[d.count++] = *p;
  }
  // p at 'e', then a sign, then the exponent's digits.
  const bool negative = p + 1 < end && p[1] == '-';
  int exp = 0;
  for (const char* e = p + 2; e < end; ++e) exp = exp * 10 + (*e - '0');
  d.decpt = (negative ? -exp : exp) + 1;
  return d;
}

// Positional, for decpt within the layout's range: 0.00ddd, dd.ddd or ddd00.0.
inline void positional(std::string& out, const Digits& d) {
  const int nd = d.count, decpt = d.decpt;
  if (decpt <= 0) {
    out += "0.";
    out.append(static_cast<size_t>(-decpt), '0');
    out.append(d.digits, nd);
  } else if (decpt >= nd) {
    out.append(d.digits, nd);
    out.append(static_cast<size_t>(decpt - nd), '0');
    out += ".0";
  } else {
    out.append(d.digits, decpt);
    out += '.';
    out.append(d.digits + decpt, nd - decpt);
  }
}

inline void mantissa(std::string& out, const Digits& d) {
  out += d.digits[0];
  if (d.count > 1) {
    out += '.';
    out.append(d.digits + 1, d.count - 1);
  }
  out += 'e';
}

inline void append_repr(std::string& out, double x) {
  if (std::isnan(x)) {
    out += "nan";
    return;
  }
  if (std::isinf(x)) {
    out += x < 0 ? "-inf" : "inf";
    return;
  }
  const Digits d = shortest(x);
  if (d.negative) out += '-';
  if (d.decpt <= -4 || d.decpt > 16) {
    mantissa(out, d);
    const int exp = d.decpt - 1;
    out += exp < 0 ? '-' : '+';
    const int a = std::abs(exp);  // two digits at least, three at most (|exp| <= 324)
    if (a >= 100) out += static_cast<char>('0' + a / 100);
    out += static_cast<char>('0' + a / 10 % 10);
    out += static_cast<char>('0' + a % 10);
  } else {
    positional(out, d);
  }
}

inline void append_json(std::string& out, double x) {
  if (std::isnan(x)) {
    out += "\"NaN\"";
    return;
  }
  if (std::isinf(x)) {
    out += x < 0 ? "\"-Infinity\"" : "\"Infinity\"";
    return;
  }
  const Digits d = shortest(x);
  if (d.negative) out += '-';
  if (d.decpt <= -5 || d.decpt > 16) {
    mantissa(out, d);
    if (d.decpt > 1) out += '+';
    out += std::to_string(d.decpt - 1);
  } else {
    positional(out, d);
  }
}

}  // namespace floats
