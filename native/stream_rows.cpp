// Rows of numbers straight from a block of the stream (RobotState or Clearance lines, as the
// serializer writes them), for the viewer and the collision service: the fields they use,
// without a pydantic model per line.
//
// A line is read only when it is laid out exactly as pydantic's serializer writes a valid
// message: the model's fields in the model's order, every one present, no whitespace, numbers
// as JSON numbers (an integer literal in a float field as the integer, so "-0" reads as 0.0,
// as pydantic-core's parser gives it), every number finite, the Vec3 and Quat lengths, a unit
// quaternion by the same sum as services.messages._geometry._unit_quaternion, plain ASCII
// strings (no escape), and `mission_id` the expected one (and a MissionId). Anything else,
// whether pydantic would take it or not, declines the whole block (None), and the caller's
// Python path (pydantic, the oracle) reads it line by line and says what is wrong. So a block
// read here is one pydantic accepts, with the same values: tests/test_native_stream_rows.py
// checks it on real missions and on lines changed at random.
#include <Python.h>

#include <boost/python.hpp>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace bp = boost::python;

namespace {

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
bool pose(Cursor& c, std::vector<double>& out) {
  return c.lit("{\"position\":") && c.numbers(out, 3, 3) && c.lit(",\"quaternion\":") &&
         c.quaternion(out) && c.lit("}");
}

// Lines of `block` (split at '\n'): calls read(cursor) for each, which must consume it all.
template <class Read>
bool each_line(const std::string& block, Read read) {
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
bool mission_id_ok(const std::string& id) {
  if (id.empty() || id.size() > 63 || id[0] == '-') return false;
  for (const char c : id) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-')) return false;
  }
  return true;
}

bp::object packed(const std::vector<double>& rows, size_t columns) {
  PyObject* data = PyBytes_FromStringAndSize(reinterpret_cast<const char*>(rows.data()),
                                             static_cast<Py_ssize_t>(rows.size() * sizeof(double)));
  if (data == nullptr) bp::throw_error_already_set();
  return bp::make_tuple(bp::object(bp::handle<>(data)), columns);
}

// State rows: seq, t, base position (3), base quaternion (4), probe position (3), system CoM
// (3), err_pos, err_rot, sigma_min, then q; (bytes of float64 rows, columns), or None.
bp::object state_rows(const std::string& block, const std::string& mission_id) {
  if (!mission_id_ok(mission_id)) return bp::object();
  const std::string head = "{\"mission_id\":\"" + mission_id + "\",\"seq\":";
  std::vector<double> rows;
  std::vector<double> scratch;
  long joints = -1;
  const bool ok = each_line(block, [&](Cursor& c) {
    double seq, t, x;
    scratch.clear();
    if (!c.lit(head.c_str()) || !c.integer(seq) || !c.lit(",\"t\":") || !c.number(t)) return false;
    rows.push_back(seq);
    rows.push_back(t);
    if (!c.lit(",\"base\":") || !pose(c, rows)) return false;
    if (!c.lit(",\"base_twist\":") || !c.numbers(scratch, 6, 6)) return false;
    size_t n = 0;
    std::vector<double> q;
    if (!c.lit(",\"q\":") || !c.numbers(q, 0, -1, &n)) return false;
    if (joints < 0) joints = static_cast<long>(n);
    if (static_cast<long>(n) != joints) return false;  // the block's rows are of one width
    if (!c.lit(",\"dq\":") || !c.numbers(scratch, 0, -1)) return false;
    scratch.clear();
    if (!c.lit(",\"ee\":") || !pose(c, scratch)) return false;
    rows.insert(rows.end(), scratch.begin(), scratch.begin() + 3);
    if (!c.lit(",\"ee_ref\":") || !pose(c, scratch)) return false;
    double err_pos, err_rot, sigma;
    if (!c.lit(",\"err_pos\":") || !c.number(err_pos) || !c.lit(",\"err_rot\":") ||
        !c.number(err_rot))
      return false;
    if (!c.lit(",\"momentum\":") || !c.numbers(scratch, 6, 6)) return false;
    if (!c.lit(",\"com\":") || !c.numbers(rows, 3, 3)) return false;
    if (!c.lit(",\"sigma_min\":") || !c.number(sigma)) return false;
    if (!c.lit(",\"rate_limited\":") || !c.boolean(x)) return false;
    if (!c.lit(",\"segment\":") || !c.text(nullptr)) return false;
    if (!c.lit(",\"tau\":") || !c.numbers(scratch, 0, -1) || !c.lit("}")) return false;
    rows.push_back(err_pos);
    rows.push_back(err_rot);
    rows.push_back(sigma);
    rows.insert(rows.end(), q.begin(), q.end());
    return true;
  });
  if (!ok) return bp::object();
  return packed(rows, 18 + static_cast<size_t>(joints));
}

// PairDistance: {"a":"..","b":"..","distance":x,"point_a":[3],"point_b":[3]}; the names and the
// points kept when asked.
bool pair(Cursor& c, std::string* a, std::string* b, std::vector<double>& points) {
  double d;
  return c.lit("{\"a\":") && c.text(a) && c.lit(",\"b\":") && c.text(b) &&
         c.lit(",\"distance\":") && c.number(d) && c.lit(",\"point_a\":") &&
         c.numbers(points, 3, 3) && c.lit(",\"point_b\":") && c.numbers(points, 3, 3) &&
         c.lit("}");
}

// Clearance rows: seq, t, min_distance, in_collision, below_margin, the closest pair's point_a
// (3) and point_b (3); ((bytes of float64 rows, columns), [a, b, a, b, ...] of the closest
// pairs), or None.
bp::object clearance_rows(const std::string& block, const std::string& mission_id) {
  if (!mission_id_ok(mission_id)) return bp::object();
  const std::string head = "{\"mission_id\":\"" + mission_id + "\",\"seq\":";
  std::vector<double> rows;
  std::vector<double> scratch;
  bp::list names;
  std::string a, b;
  const bool ok = each_line(block, [&](Cursor& c) {
    double seq, t, distance, hit, below;
    if (!c.lit(head.c_str()) || !c.integer(seq) || !c.lit(",\"t\":") || !c.number(t) ||
        !c.lit(",\"min_distance\":") || !c.number(distance))
      return false;
    std::vector<double> points;
    if (!c.lit(",\"closest\":") || !pair(c, &a, &b, points)) return false;
    if (!c.lit(",\"in_collision\":") || !c.boolean(hit) || !c.lit(",\"below_margin\":") ||
        !c.boolean(below) || !c.lit(",\"closest_pairs\":[") )
      return false;
    if (!c.lit("]")) {
      do {
        scratch.clear();
        if (!pair(c, nullptr, nullptr, scratch)) return false;
      } while (c.lit(","));
      if (!c.lit("]")) return false;
    }
    if (!c.lit("}")) return false;
    rows.insert(rows.end(), {seq, t, distance, hit, below});
    rows.insert(rows.end(), points.begin(), points.end());
    names.append(a);
    names.append(b);
    return true;
  });
  if (!ok) return bp::object();
  return bp::make_tuple(packed(rows, 11), names);
}

}  // namespace

// Registered from the one BOOST_PYTHON_MODULE (native/mission_loop.cpp).
void export_stream_rows() {
  bp::def("state_rows", &state_rows, bp::args("block", "mission_id"),
          "A block of RobotState lines as numbers, or None (services.native.state_numbers).");
  bp::def("clearance_rows", &clearance_rows, bp::args("block", "mission_id"),
          "A block of Clearance lines as numbers, or None (services.native.clearance_numbers).");
}
