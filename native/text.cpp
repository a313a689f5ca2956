// The text log's numbers: repr() of floats, the same characters, without a Python call each
// (native/floats.hpp: append_repr). services.recorder.textlog keeps the pydantic-core path as
// the oracle, and tests/test_textlog.py checks both against repr on random floats of every
// exponent.
#include <Python.h>

#include <boost/python.hpp>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include "floats.hpp"
#include "json_lines.hpp"

namespace bp = boost::python;

namespace {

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
    floats::append_repr(out, x);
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

// A text-log row straight from a parsed state (a dict of the JSON payload), by the plan
// services.recorder.textlog makes from its COLUMNS: the same characters as csv_line. Anything
// the plan does not expect (a missing field, a number as a string, a float flag, ...) gives
// None, and the Python path reads that state, with the error it raises.
class CsvRow {
 public:
  enum Kind { kOne = 0, kMany = 1, kPerJoint = 2, kFlag = 3, kText = 4 };

  // plan: (key, subkey or None, kind, default or None) per column, in the row's order.
  explicit CsvRow(const bp::object& plan) {
    const Py_ssize_t n = bp::len(plan);
    for (Py_ssize_t i = 0; i < n; ++i) {
      const bp::object c = plan[i];
      Column col{bp::object(c[0]), bp::object(c[1]), bp::extract<int>(c[2]), bp::object(c[3])};
      if (!PyUnicode_Check(col.key.ptr()) || (!col.sub.is_none() && !PyUnicode_Check(col.sub.ptr())) ||
          col.kind < kOne || col.kind > kText) {
        PyErr_SetString(PyExc_ValueError, "CsvRow: a column is (key, subkey or None, kind 0-4, default)");
        bp::throw_error_already_set();
      }
      columns_.push_back(col);
      sources_.push_back(source(col));
    }
  }

  // One state's line, read as it travelled (native/json_lines.hpp's layout, of `mission_id`):
  // (the fields a recording derives its Foxglove records from, as a dict of them: t, base, q,
  // ee; its text-log row, the characters `row` writes of the same state parsed), or None: a
  // line laid out any other way, or a plan naming a field no state line has. The numbers are
  // the JSON's, read to the nearest double as pydantic-core's parser reads them.
  bp::object record(const std::string& line, const std::string& mission_id) {
    if (!json_lines::mission_id_ok(mission_id)) return bp::object();
    if (mission_id != mission_id_) {
      mission_id_ = mission_id;
      head_ = json_lines::line_head(mission_id);
    }
    json_lines::Cursor c(line.data(), line.data() + line.size());
    json_lines::StateLine& s = state_;
    if (!json_lines::read_state(c, head_, s) || !c.done()) return bp::object();
    std::string& out = text_;
    out.clear();
    size_t joints = 0;
    for (size_t i = 0; i < columns_.size(); ++i) {
      const Column& col = columns_[i];
      const Source src = sources_[i];
      if (src == kNone) return bp::object();
      if (i) out += ',';
      const std::vector<double>* list = values(src);
      if (col.kind == kOne) {
        if (list != nullptr || src == kSegment || src == kRateLimited) return bp::object();
        floats::append_repr(out, scalar(src));
      } else if (col.kind == kMany || col.kind == kPerJoint) {
        if (list == nullptr) return bp::object();
        if (col.kind == kPerJoint && joints > 0 && list->empty()) {
          for (size_t j = 0; j < joints; ++j) out += j ? ",nan" : "nan";
          continue;
        }
        if (col.kind == kPerJoint && joints == 0) joints = list->size();
        if (list->empty()) return bp::object();
        for (size_t j = 0; j < list->size(); ++j) {
          if (j) out += ',';
          floats::append_repr(out, (*list)[j]);
        }
      } else if (src == kSegment && col.kind == kText) {
        out += s.segment;
      } else if (src == kRateLimited || src == kSeq) {  // a bool or an int: str(int(v))
        if (src == kSeq || col.kind == kFlag) {
          out += std::to_string(static_cast<long long>(scalar(src)));
        } else {
          return bp::object();  // str(True) is "True": the Python path's
        }
      } else {
        return bp::object();  // a float as a flag or a text: the Python path says why not
      }
    }
    PyObject* text = PyUnicode_FromStringAndSize(out.data(), static_cast<Py_ssize_t>(out.size()));
    if (text == nullptr) bp::throw_error_already_set();
    bp::dict base, ee, m;
    base["position"] = floats_list(s.base, 0, 3);
    base["quaternion"] = floats_list(s.base, 3, 7);
    ee["position"] = floats_list(s.ee, 0, 3);
    ee["quaternion"] = floats_list(s.ee, 3, 7);
    m["t"] = s.t;
    m["base"] = base;
    m["q"] = floats_list(s.q, 0, s.q.size());
    m["ee"] = ee;
    return bp::make_tuple(m, bp::object(bp::handle<>(text)));
  }

  bp::object row(const bp::object& state) const {
    PyObject* s = state.ptr();
    if (!PyDict_Check(s)) return bp::object();
    std::string out;
    out.reserve(1024);
    Py_ssize_t joints = 0;
    bool first = true;
    for (const Column& c : columns_) {
      PyObject* v = value(s, c);
      if (v == nullptr) return bp::object();
      if (!first) out += ',';
      first = false;
      if (c.kind == kOne) {
        double x;
        if (!number(v, x)) return bp::object();
        floats::append_repr(out, x);
      } else if (c.kind == kMany || c.kind == kPerJoint) {
        // Left out, empty or null (no torques), once the joints are known: nan for each.
        if (c.kind == kPerJoint && joints > 0 && PyObject_IsTrue(v) == 0) {
          for (Py_ssize_t j = 0; j < joints; ++j) out += j ? ",nan" : "nan";
          continue;
        }
        PyErr_Clear();  // (IsTrue's, if it failed: then v is no list either)
        if (!PyList_Check(v) && !PyTuple_Check(v)) return bp::object();
        const Py_ssize_t n = PySequence_Fast_GET_SIZE(v);
        if (c.kind == kPerJoint && joints == 0) joints = n;
        if (n == 0) return bp::object();  // an empty column: the Python path's row
        PyObject** items = PySequence_Fast_ITEMS(v);
        for (Py_ssize_t j = 0; j < n; ++j) {
          double x;
          if (!number(items[j], x)) return bp::object();
          if (j) out += ',';
          floats::append_repr(out, x);
        }
      } else if (!text(v, c.kind, out)) {
        return bp::object();
      }
    }
    PyObject* line = PyUnicode_FromStringAndSize(out.data(), static_cast<Py_ssize_t>(out.size()));
    if (line == nullptr) bp::throw_error_already_set();
    return bp::object(bp::handle<>(line));
  }

 private:
  struct Column {
    bp::object key, sub;
    int kind;
    bp::object fallback;  // the value of a top-level field left out (None: required)
  };

  // Where a column's value is in a StateLine (kNone: in no state line).
  enum Source {
    kNone, kSeq, kT, kBasePosition, kBaseQuaternion, kBaseTwist, kQ, kDq, kEePosition,
    kEeQuaternion, kEeRefPosition, kEeRefQuaternion, kErrPos, kErrRot, kMomentum, kCom,
    kSigmaMin, kRateLimited, kSegment, kTau
  };

  static Source source(const Column& c) {
    const std::string key = bp::extract<std::string>(c.key);
    const std::string sub = c.sub.is_none() ? "" : std::string(bp::extract<std::string>(c.sub));
    static const std::pair<const char*, Source> top[] = {
        {"seq", kSeq}, {"t", kT}, {"base_twist", kBaseTwist}, {"q", kQ}, {"dq", kDq},
        {"err_pos", kErrPos}, {"err_rot", kErrRot}, {"momentum", kMomentum}, {"com", kCom},
        {"sigma_min", kSigmaMin}, {"rate_limited", kRateLimited}, {"segment", kSegment},
        {"tau", kTau}};
    static const std::pair<const char*, Source> poses[] = {
        {"base.position", kBasePosition}, {"base.quaternion", kBaseQuaternion},
        {"ee.position", kEePosition}, {"ee.quaternion", kEeQuaternion},
        {"ee_ref.position", kEeRefPosition}, {"ee_ref.quaternion", kEeRefQuaternion}};
    if (sub.empty()) {
      for (const auto& [name, s] : top)
        if (key == name) return s;
    } else {
      for (const auto& [name, s] : poses)
        if (key + "." + sub == name) return s;
    }
    return kNone;
  }

  // A list field's numbers (a pose's part copied into `part_`), or nullptr for a scalar.
  const std::vector<double>* values(Source src) {
    const json_lines::StateLine& s = state_;
    auto slice = [&](const std::vector<double>& v, size_t from, size_t to) {
      part_.assign(v.begin() + static_cast<long>(from), v.begin() + static_cast<long>(to));
      return &part_;
    };
    switch (src) {
      case kBasePosition: return slice(s.base, 0, 3);
      case kBaseQuaternion: return slice(s.base, 3, 7);
      case kEePosition: return slice(s.ee, 0, 3);
      case kEeQuaternion: return slice(s.ee, 3, 7);
      case kEeRefPosition: return slice(s.ee_ref, 0, 3);
      case kEeRefQuaternion: return slice(s.ee_ref, 3, 7);
      case kBaseTwist: return &s.base_twist;
      case kQ: return &s.q;
      case kDq: return &s.dq;
      case kMomentum: return &s.momentum;
      case kCom: return &s.com;
      case kTau: return &s.tau;
      default: return nullptr;
    }
  }

  double scalar(Source src) const {
    const json_lines::StateLine& s = state_;
    switch (src) {
      case kSeq: return s.seq;
      case kT: return s.t;
      case kErrPos: return s.err_pos;
      case kErrRot: return s.err_rot;
      case kSigmaMin: return s.sigma_min;
      case kRateLimited: return s.rate_limited;
      default: return 0.0;
    }
  }

  static bp::object floats_list(const std::vector<double>& v, size_t from, size_t to) {
    PyObject* list = PyList_New(static_cast<Py_ssize_t>(to - from));
    if (list == nullptr) bp::throw_error_already_set();
    for (size_t i = from; i < to; ++i) {
      PyObject* x = PyFloat_FromDouble(v[i]);
      if (x == nullptr) {
        Py_DECREF(list);
        bp::throw_error_already_set();
      }
      PyList_SET_ITEM(list, static_cast<Py_ssize_t>(i - from), x);
    }
    return bp::object(bp::handle<>(list));
  }

  // Borrowed; nullptr (no error set) where the field is not there.
  static PyObject* value(PyObject* s, const Column& c) {
    PyObject* v = PyDict_GetItemWithError(s, c.key.ptr());
    if (v == nullptr) {
      PyErr_Clear();
      return c.sub.is_none() && !c.fallback.is_none() ? c.fallback.ptr() : nullptr;
    }
    if (c.sub.is_none()) return v;
    if (!PyDict_Check(v)) return nullptr;
    PyObject* inner = PyDict_GetItemWithError(v, c.sub.ptr());
    if (inner == nullptr) PyErr_Clear();
    return inner;
  }

  // float(v) for a float, an int (a bool too, as float() takes it) or the wire's spelling of
  // nan and the infinities (messages carry them as the strings "NaN", "Infinity",
  // "-Infinity"); false for anything else.
  static bool number(PyObject* v, double& x) {
    if (PyFloat_Check(v)) {
      x = PyFloat_AS_DOUBLE(v);
      return true;
    }
    if (PyUnicode_Check(v)) {
      if (PyUnicode_CompareWithASCIIString(v, "NaN") == 0) {
        x = std::numeric_limits<double>::quiet_NaN();
      } else if (PyUnicode_CompareWithASCIIString(v, "Infinity") == 0) {
        x = std::numeric_limits<double>::infinity();
      } else if (PyUnicode_CompareWithASCIIString(v, "-Infinity") == 0) {
        x = -std::numeric_limits<double>::infinity();
      } else {
        return false;
      }
      return true;
    }
    if (PyLong_Check(v)) {
      x = PyLong_AsDouble(v);
      if (x == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        return false;
      }
      return true;
    }
    return false;
  }

  // A flag as str(int(v)) (a bool or an int), a text as str(v) (a str or an int, not a bool).
  static bool text(PyObject* v, int kind, std::string& out) {
    if (kind == kFlag && PyBool_Check(v)) {
      out += v == Py_True ? '1' : '0';
      return true;
    }
    if (PyLong_Check(v) && (kind == kFlag || !PyBool_Check(v))) {
      int overflow = 0;
      const long long i = PyLong_AsLongLongAndOverflow(v, &overflow);
      if (overflow || (i == -1 && PyErr_Occurred())) {
        PyErr_Clear();
        return false;
      }
      out += std::to_string(i);
      return true;
    }
    if (kind == kText && PyUnicode_Check(v)) {
      Py_ssize_t size = 0;
      const char* utf8 = PyUnicode_AsUTF8AndSize(v, &size);
      if (utf8 == nullptr) {
        PyErr_Clear();
        return false;
      }
      out.append(utf8, static_cast<size_t>(size));
      return true;
    }
    return false;
  }

  std::vector<Column> columns_;
  std::vector<Source> sources_;
  // What `record` keeps from call to call (its buffers' capacity, the mission's line head).
  json_lines::StateLine state_;
  std::vector<double> part_;
  std::string text_, mission_id_, head_;
};

}  // namespace

// Registered from the one BOOST_PYTHON_MODULE (native/mission_loop.cpp).
void export_text() {
  bp::def("repr_float_rows", &repr_float_rows, bp::args("rows"),
          "[','.join(map(repr, row)) for row in rows], for rows of floats.");
  bp::class_<CsvRow>("CsvRow", "A text-log row from a parsed state (services.recorder.textlog).",
                     bp::init<bp::object>(bp::args("self", "plan")))
      .def("row", &CsvRow::row, bp::args("self", "state"))
      .def("record", &CsvRow::record, bp::args("self", "line", "mission_id"));
}
