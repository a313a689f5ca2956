// A Clearance as the bus carries it, written straight from the check's numbers: the bytes
// pydantic's serializer writes for the same Clearance (the fields in the model's order, floats
// as native/floats.hpp's append_json), without the six models a state it costs in Python.
// services.collision.checker keeps encode(check(state)) as the oracle, and
// tests/test_collision_line.py checks the two byte for byte on whole missions and on random
// floats of every exponent.
#include <Python.h>

#include <boost/python.hpp>
#include <string>

#include "floats.hpp"

namespace bp = boost::python;

namespace {

// bytes (a name already in JSON, quotes included) appended; false with a Python error set.
bool append_bytes(std::string& out, PyObject* b) {
  char* data = nullptr;
  Py_ssize_t size = 0;
  if (PyBytes_AsStringAndSize(b, &data, &size) != 0) return false;
  out.append(data, static_cast<size_t>(size));
  return true;
}

bool append_float(std::string& out, PyObject* v) {
  const double x = PyFloat_AsDouble(v);
  if (x == -1.0 && PyErr_Occurred()) return false;
  floats::append_json(out, x);
  return true;
}

// [x,y,z] of a sequence of three floats.
bool append_point(std::string& out, PyObject* p) {
  PyObject* fast = PySequence_Fast(p, "clearance_line: a witness point is a sequence of 3 floats");
  if (fast == nullptr) return false;
  bool ok = PySequence_Fast_GET_SIZE(fast) == 3;
  if (!ok) PyErr_SetString(PyExc_ValueError, "clearance_line: a witness point has 3 coordinates");
  out += '[';
  for (Py_ssize_t i = 0; ok && i < 3; ++i) {
    if (i) out += ',';
    ok = append_float(out, PySequence_Fast_GET_ITEM(fast, i));
  }
  out += ']';
  Py_DECREF(fast);
  return ok;
}

// {"a":..,"b":..,"distance":..,"point_a":[..],"point_b":[..]} of (pair, distance, pa, pb);
// `distance` set to the pair's distance.
bool append_pair(std::string& out, PyObject* near, PyObject* names, double& distance) {
  if (!PyTuple_Check(near) || PyTuple_GET_SIZE(near) != 4) {
    PyErr_SetString(PyExc_ValueError, "clearance_line: a nearest pair is (pair, distance, point_a, point_b)");
    return false;
  }
  const Py_ssize_t k = PyLong_AsSsize_t(PyTuple_GET_ITEM(near, 0));
  if (k == -1 && PyErr_Occurred()) return false;
  if (k < 0 || k >= PyList_GET_SIZE(names)) {
    PyErr_SetString(PyExc_IndexError, "clearance_line: a pair index out of the names");
    return false;
  }
  PyObject* ab = PyList_GET_ITEM(names, k);
  if (!PyTuple_Check(ab) || PyTuple_GET_SIZE(ab) != 2) {
    PyErr_SetString(PyExc_ValueError, "clearance_line: names are (a, b) pairs of JSON bytes");
    return false;
  }
  distance = PyFloat_AsDouble(PyTuple_GET_ITEM(near, 1));
  if (distance == -1.0 && PyErr_Occurred()) return false;
  out += "{\"a\":";
  if (!append_bytes(out, PyTuple_GET_ITEM(ab, 0))) return false;
  out += ",\"b\":";
  if (!append_bytes(out, PyTuple_GET_ITEM(ab, 1))) return false;
  out += ",\"distance\":";
  floats::append_json(out, distance);
  out += ",\"point_a\":";
  if (!append_point(out, PyTuple_GET_ITEM(near, 2))) return false;
  out += ",\"point_b\":";
  if (!append_point(out, PyTuple_GET_ITEM(near, 3))) return false;
  out += '}';
  return true;
}

// head: b'{"mission_id":"<id>","seq":'; nearest: the check's closest pairs, nearest first;
// names: each pair's (a, b) as JSON bytes; margin: the safety clearance.
bp::object clearance_line(const bp::object& head, long long seq, double t, const bp::list& nearest,
                          const bp::list& names, double margin) {
  const Py_ssize_t n = bp::len(nearest);
  if (n < 1) {
    PyErr_SetString(PyExc_ValueError, "clearance_line: no nearest pair");
    bp::throw_error_already_set();
  }
  std::string out;
  out.reserve(256 + 160 * static_cast<size_t>(n));
  if (!append_bytes(out, head.ptr())) bp::throw_error_already_set();
  out += std::to_string(seq);
  out += ",\"t\":";
  floats::append_json(out, t);
  out += ",\"min_distance\":";
  PyObject* first = PyList_GET_ITEM(nearest.ptr(), 0);
  double m = 0.0;
  std::string closest;
  if (!append_pair(closest, first, names.ptr(), m)) bp::throw_error_already_set();
  floats::append_json(out, m);
  out += ",\"closest\":";
  out += closest;
  out += m <= 0.0 ? ",\"in_collision\":true" : ",\"in_collision\":false";
  out += m < margin ? ",\"below_margin\":true" : ",\"below_margin\":false";
  out += ",\"closest_pairs\":[";
  out += closest;
  for (Py_ssize_t i = 1; i < n; ++i) {
    double d = 0.0;
    out += ',';
    if (!append_pair(out, PyList_GET_ITEM(nearest.ptr(), i), names.ptr(), d)) bp::throw_error_already_set();
  }
  out += "]}";
  PyObject* bytes = PyBytes_FromStringAndSize(out.data(), static_cast<Py_ssize_t>(out.size()));
  if (bytes == nullptr) bp::throw_error_already_set();
  return bp::object(bp::handle<>(bytes));
}

}  // namespace

// Registered from the one BOOST_PYTHON_MODULE (native/mission_loop.cpp).
void export_clearance_line() {
  bp::def("clearance_line", &clearance_line,
          bp::args("head", "seq", "t", "nearest", "names", "margin"),
          "A Clearance's JSON bytes from the check's numbers (services.collision.checker).");
}
