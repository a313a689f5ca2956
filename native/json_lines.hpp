// Reading the stream's JSON lines as pydantic's serializer writes them, without a parser: a
// cursor that takes the expected literals and numbers in order, and the pieces every stream
// reader shares (a Pose, a block's lines, a MissionId). Used by native/stream_rows.cpp (the
// viewer's rows, the collision service's configurations) and native/text.cpp (the recorder's
// text-log row straight from a state's line).
#pragma once

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace json_lines {

class Cursor {
 public:
  Cursor(const char* p, const char* end) : p_(p), end_(end) {}

  bool done() const { return p_ == end_; }

  bool lit(const char* s) {
    const size_t n = std::strlen(s);
    if (static_cast<size_t>(end_ - p_) < n || std::memcmp(p_, s, n) != 0) return false;
    p_ += n;
    return true;
  }

  // A JSON number: -?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)?, finite.
  bool number(double& out, bool* integer = nullptr) {
    const char* start = p_;
    const char* q = p_;
    if (q < end_ && *q == '-') ++q;
    if (q >= end_ || !digit(*q)) return false;
    if (*q == '0') {
      ++q;
    } else {
      while (q < end_ && digit(*q)) ++q;
    }
    const char* int_end = q;
    bool whole = true;
    if (q < end_ && *q == '.') {
      whole = false;
      ++q;
      if (q >= end_ || !digit(*q)) return false;
      while (q < end_ && digit(*q)) ++q;
    }
    if (q < end_ && (*q == 'e' || *q == 'E')) {
      whole = false;
      ++q;
      if (q < end_ && (*q == '+' || *q == '-')) ++q;
      if (q >= end_ || !digit(*q)) return false;
      while (q < end_ && digit(*q)) ++q;
    }
    if (whole) {
      // An integer: read as one (a double holds it exactly up to 15 digits), then converted.
      if (int_end - start - (*start == '-') > 15) return false;
      long long v = 0;
      const auto r = std::from_chars(start, int_end, v);
      if (r.ec != std::errc() || r.ptr != int_end) return false;
      out = static_cast<double>(v);
    } else {
      const auto r = std::from_chars(start, q, out);
      if (r.ec != std::errc() || r.ptr != q || !std::isfinite(out)) return false;
    }
    if (integer != nullptr) *integer = whole;
    p_ = q;
    return true;
  }

  bool integer(double& out) {
    bool whole = false;
    return number(out, &whole) && whole;
  }

  // [n, n, ...] of `min`..`max` numbers (max < 0: any number), appended to `out`.
  bool numbers(std::vector<double>& out, long min, long max, size_t* count = nullptr) {
    if (!lit("[")) return false;
    size_t n = 0;
    if (!lit("]")) {
      do {
        double x;
        if (!number(x)) return false;
        out.push_back(x);
        ++n;
      } while (lit(","));
      if (!lit("]")) return false;
    }
    if (static_cast<long>(n) < min || (max >= 0 && static_cast<long>(n) > max)) return false;
    if (count != nullptr) *count = n;
    return true;
  }

  // A quaternion: four numbers of unit norm, as _unit_quaternion sums them (Python 3.11's sum
// adds floats one after the other, from 0).
  bool quaternion(std::vector<double>& out) {
    const size_t at = out.size();
    if (!numbers(out, 4, 4)) return false;
    double s = 0.0;
    for (size_t i = at; i < at + 4; ++i) s += out[i] * out[i];
    return std::fabs(std::sqrt(s) - 1.0) <= 1e-6;
  }

  // "..." of printable ASCII without a quote or an escape; appended to `out` if given.
  bool text(std::string* out) {
    if (!lit("\"")) return false;
    const char* start = p_;
    while (p_ < end_ && *p_ != '"') {
      const unsigned char c = static_cast<unsigned char>(*p_);
      if (c < 0x20 || c > 0x7e || c == '\\') return false;
      ++p_;
    }
    if (p_ >= end_) return false;
    if (out != nullptr) out->assign(start, p_);
    ++p_;
    return true;
  }

  bool boolean(double& out) {
    if (lit("true")) {
      out = 1.0;
      return true;
    }
    if (lit("false")) {
      out = 0.0;
      return true;
    }
    return false;
  }

 private:
  static bool digit(char c) { return c >= '0' && c <= '9'; }
  const char* p_;
  const char* end_;
};

// Pose: {"position":[3],"quaternion":[4]}; keeps the position and the quaternion in `out`.
inline bool pose(Cursor& c, std::vector<double>& out) {
  return c.lit("{\"position\":") && c.numbers(out, 3, 3) && c.lit(",\"quaternion\":") &&
         c.quaternion(out) && c.lit("}");
}

// Lines of `block` (split at '\n'): calls read(cursor) for each, which must consume it all.
template <class Read>
inline bool each_line(const std::string& block, Read read) {
  const char* p = block.data();
  const char* end = p + block.size();
  while (true) {
    const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<size_t>(end - p)));
    const char* line_end = nl != nullptr ? nl : end;
    Cursor c(p, line_end);
    if (!read(c) || !c.done()) return false;
    if (nl == nullptr) return true;
    p = nl + 1;
  }
}

// MissionId's pattern, ^[a-z0-9][a-z0-9-]{0,62}$: a key may name a mission no message may
// carry (the key's chunk has no length limit).
inline bool mission_id_ok(const std::string& id) {
  if (id.empty() || id.size() > 63 || id[0] == '-') return false;
  for (const char c : id) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-')) return false;
  }
  return true;
}

// A RobotState line, every field (services.messages.RobotState, in its order). Kept from line
// to line by a reader, so its lists keep their capacity.
struct StateLine {
  double seq = 0, t = 0;
  std::vector<double> base, base_twist, q, dq, ee, ee_ref, momentum, com, tau;  // poses: xyz + xyzw
  double err_pos = 0, err_rot = 0, sigma_min = 0, rate_limited = 0;
  std::string segment;
};

// One RobotState line as the serializer writes it, `head` being its start up to the seq's value
// (`{"mission_id":"<id>","seq":`): false where it is laid out any other way (the line is then
// the caller's Python path's).
inline bool read_state(Cursor& c, const std::string& head, StateLine& s) {
  for (auto* v : {&s.base, &s.base_twist, &s.q, &s.dq, &s.ee, &s.ee_ref, &s.momentum, &s.com, &s.tau})
    v->clear();
  return c.lit(head.c_str()) && c.integer(s.seq) && c.lit(",\"t\":") && c.number(s.t) &&
         c.lit(",\"base\":") && pose(c, s.base) && c.lit(",\"base_twist\":") &&
         c.numbers(s.base_twist, 6, 6) && c.lit(",\"q\":") && c.numbers(s.q, 0, -1) &&
         c.lit(",\"dq\":") && c.numbers(s.dq, 0, -1) && c.lit(",\"ee\":") && pose(c, s.ee) &&
         c.lit(",\"ee_ref\":") && pose(c, s.ee_ref) && c.lit(",\"err_pos\":") &&
         c.number(s.err_pos) && c.lit(",\"err_rot\":") && c.number(s.err_rot) &&
         c.lit(",\"momentum\":") && c.numbers(s.momentum, 6, 6) && c.lit(",\"com\":") &&
         c.numbers(s.com, 3, 3) && c.lit(",\"sigma_min\":") && c.number(s.sigma_min) &&
         c.lit(",\"rate_limited\":") && c.boolean(s.rate_limited) && c.lit(",\"segment\":") &&
         c.text(&s.segment) && c.lit(",\"tau\":") && c.numbers(s.tau, 0, -1) && c.lit("}");
}

// `{"mission_id":"<id>","seq":`, the start of every line of that mission's stream.
inline std::string line_head(const std::string& mission_id) {
  return "{\"mission_id\":\"" + mission_id + "\",\"seq\":";
}

}  // namespace json_lines
