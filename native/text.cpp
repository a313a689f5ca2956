// The text log's numbers: repr() of floats, the same characters, without a Python call each.
//
// Python's repr(float) is PyOS_double_to_string(x, 'r', 0, Py_DTSF_ADD_DOT_0): the shortest
// digits that read back as the same double, laid out positionally when the decimal point
// falls within -4 < decpt <= 16 (decpt: the point's place after the first digit, 1 for
// 1.5), else as d[.ddd]e±XX with at least two exponent digits; a whole number positionally
// ends in ".0"; nan, inf, -inf. std::to_chars (libstdc++: Ryu) gives the shortest round-trip
// digits, the nearest to the value among the shortest, as Python's dtoa does; the layout is
// done here. services.recorder.textlog keeps the pydantic-core path as the oracle, and
// tests/test_textlog.py checks both against repr on random floats of every exponent.
#include <Python.h>

#include <boost/python.hpp>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <string>

namespace bp = boost::python;

namespace {

void append_repr(std::string& out, double x) {
  if (std::isnan(x)) {
    out += "nan";
    return;
  }
  if (std::isinf(x)) {
    out += x < 0 ? "-inf" : "inf";
    return;
  }
  char buf[40];
  const auto res = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific);
  const char* p = buf;
  const char* const end = res.ptr;
  if (*p == '-') {
    out += '-';
    ++p;
  }
  char digits[24];
  int nd = 0;
  for (; p < end && *p != 'e'; ++p) {
    if (*p != '.') digits[nd++] = *p;
  }
  // p at 'e', then a sign, then the exponent's digits.
  const bool negative = p + 1 < end && p[1] == '-';
  int exp = 0;
  for (const char* e = p + 2; e < end; ++e) exp = exp * 10 + (*e - '0');
  if (negative) exp = -exp;
  const int decpt = exp + 1;
  if (decpt <= -4 || decpt > 16) {
    out += digits[0];
    if (nd > 1) {
      out += '.';
      out.append(digits + 1, nd - 1);
    }
    out += 'e';
    out += exp < 0 ? '-' : '+';
    const int a = std::abs(exp);
    if (a < 10) out += '0';
    out += std::to_string(a);
  } else if (decpt <= 0) {
    out += "0.";
    out.append(static_cast<size_t>(-decpt), '0');
    out.append(digits, nd);
  } else if (decpt >= nd) {
    out.append(digits, nd);
    out.append(static_cast<size_t>(decpt - nd), '0');
    out += ".0";
  } else {
    out.append(digits, decpt);
    out += '.';
    out.append(digits + decpt, nd - decpt);
  }
}

// One row: `",".join(map(repr, row))` of a sequence of floats. False with a Python error set.
bool append_row(std::string& out, PyObject* row) {
  PyObject* fast = PySequence_Fast(row, "repr_float_rows: a row is a sequence of floats");
  if (fast == nullptr) return false;
  const Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
  PyObject** items = PySequence_Fast_ITEMS(fast);
  for (Py_ssize_t i = 0; i < n; ++i) {
    const double x = PyFloat_AsDouble(items[i]);
    if (x == -1.0 && PyErr_Occurred()) {
      Py_DECREF(fast);
      return false;
    }
    if (i) out += ',';
    append_repr(out, x);
  }
  Py_DECREF(fast);
  return true;
}

// The list of each row's text (services.recorder.textlog.repr_float_rows).
bp::object repr_float_rows(const bp::object& rows) {
  PyObject* fast = PySequence_Fast(rows.ptr(), "repr_float_rows: a sequence of rows");
  if (fast == nullptr) bp::throw_error_already_set();
  const Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
  PyObject** items = PySequence_Fast_ITEMS(fast);
  PyObject* result = PyList_New(n);
  if (result == nullptr) {
    Py_DECREF(fast);
    bp::throw_error_already_set();
  }
  std::string text;
  for (Py_ssize_t i = 0; i < n; ++i) {
    text.clear();
    PyObject* line = append_row(text, items[i])
                         ? PyUnicode_FromStringAndSize(text.data(), static_cast<Py_ssize_t>(text.size()))
                         : nullptr;
    if (line == nullptr) {
      Py_DECREF(result);
      Py_DECREF(fast);
      bp::throw_error_already_set();
    }
    PyList_SET_ITEM(result, i, line);  // steals the reference
  }
  Py_DECREF(fast);
  return bp::object(bp::handle<>(result));
}

}  // namespace

// Registered from the one BOOST_PYTHON_MODULE (native/mission_loop.cpp).
void export_text() {
  bp::def("repr_float_rows", &repr_float_rows, bp::args("rows"),
          "[','.join(map(repr, row)) for row in rows], for rows of floats.");
}
