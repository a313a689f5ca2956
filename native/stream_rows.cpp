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

#include "json_lines.hpp"

namespace bp = boost::python;

namespace {

using json_lines::Cursor;
using json_lines::each_line;
using json_lines::mission_id_ok;
using json_lines::pose;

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
  const std::string head = json_lines::line_head(mission_id);
  std::vector<double> rows;
  json_lines::StateLine s;
  long joints = -1;
  const bool ok = each_line(block, [&](Cursor& c) {
    if (!json_lines::read_state(c, head, s)) return false;
    if (joints < 0) joints = static_cast<long>(s.q.size());
    if (static_cast<long>(s.q.size()) != joints) return false;  // the block's rows are of one width
    rows.insert(rows.end(), {s.seq, s.t});
    rows.insert(rows.end(), s.base.begin(), s.base.end());
    rows.insert(rows.end(), s.ee.begin(), s.ee.begin() + 3);
    rows.insert(rows.end(), s.com.begin(), s.com.end());
    rows.insert(rows.end(), {s.err_pos, s.err_rot, s.sigma_min});
    rows.insert(rows.end(), s.q.begin(), s.q.end());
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
  const std::string head = json_lines::line_head(mission_id);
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
