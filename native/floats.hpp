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
#include <cstring>
#include <string>

namespace floats {

enum class Layout { kRepr, kJson };

// x (finite) as `layout` writes it, into p (32 chars are enough); the end. The digits come from
// to_chars' scientific form, d[.ddd]e±XX, moved into place as they are: no copy of them first.
inline char* write_shortest(char* p, double x, Layout layout) {
  char buf[32];
  const char* const end = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific).ptr;
  const char* s = buf;
  if (*s == '-') {
    *p++ = '-';
    ++s;
  }
  const char* const e = static_cast<const char*>(std::memchr(s, 'e', static_cast<size_t>(end - s)));
  // The digits: s[0], then s[2..e) when there is a '.'.
  const char* const rest = s + 2;
  const int nd = e - s > 1 ? static_cast<int>(e - rest) + 1 : 1;
  int exp = 0;
  for (const char* q = e + 2; q < end; ++q) exp = exp * 10 + (*q - '0');
  if (e[1] == '-') exp = -exp;
  const int decpt = exp + 1;  // the decimal point's place after the first digit
  auto digits = [&](int from, int to) {  // digits [from, to) of the nd
    for (int i = from; i < to; ++i) *p++ = i == 0 ? s[0] : rest[i - 1];
  };
  const bool json = layout == Layout::kJson;
  if (decpt <= (json ? -5 : -4) || decpt > 16) {
    *p++ = s[0];
    if (nd > 1) {
      *p++ = '.';
      std::memcpy(p, rest, static_cast<size_t>(nd - 1));
      p += nd - 1;
    }
    *p++ = 'e';
    int a = exp < 0 ? -exp : exp;  // |exp| <= 324
    if (exp < 0) {
      *p++ = '-';
    } else if (!json || exp > 0) {
      *p++ = '+';
    }
    if (a >= 100) {
      *p++ = static_cast<char>('0' + a / 100);
      a %= 100;
      *p++ = static_cast<char>('0' + a / 10);
    } else if (a >= 10 || !json) {  // repr: two digits at least
      *p++ = static_cast<char>('0' + a / 10);
    }
    *p++ = static_cast<char>('0' + a % 10);
  } else if (decpt <= 0) {  // 0.00ddd
    *p++ = '0';
    *p++ = '.';
    for (int i = 0; i < -decpt; ++i) *p++ = '0';
    digits(0, nd);
  } else if (decpt >= nd) {  // ddd00.0
    digits(0, nd);
    for (int i = nd; i < decpt; ++i) *p++ = '0';
    *p++ = '.';
    *p++ = '0';
  } else {  // dd.ddd
    digits(0, decpt);
    *p++ = '.';
    digits(decpt, nd);
  }
  return p;
}

inline void append_shortest(std::string& out, double x, Layout layout) {
  const size_t at = out.size();
  out.resize(at + 32);
  char* const end = write_shortest(&out[at], x, layout);
  out.resize(static_cast<size_t>(end - out.data()));
}

inline void append_repr(std::string& out, double x) {
  if (std::isnan(x)) {
    out += "nan";
  } else if (std::isinf(x)) {
    out += x < 0 ? "-inf" : "inf";
  } else {
    append_shortest(out, x, Layout::kRepr);
  }
}

inline void append_json(std::string& out, double x) {
  if (std::isnan(x)) {
    out += "\"NaN\"";
  } else if (std::isinf(x)) {
    out += x < 0 ? "\"-Infinity\"" : "\"Infinity\"";
  } else {
    append_shortest(out, x, Layout::kJson);
  }
}

}  // namespace floats
