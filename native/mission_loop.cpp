// The kinematics core's mission loop, compiled: services/kinematics/simulation.py's `_run`
// step for step (that Python loop is the oracle, tests/test_native_loop.py compares them).
//
// Each control step of length dt (sample-and-hold):
//   1. θ̇ = J*⁻¹ (ẋ_ff + K e)  (damped least squares near a singularity), from the measured pose;
//   2. θ(t) = θ_k + (t − t_k) θ̇;
//   3. the base follows v_b = G(θ(t)) θ̇ on SE(3), a 4th-order Magnus step from G at the start,
//      middle and end of the step (docs/physics.md).
// The loop runs in C++ until a state is due (every `decimation` steps, the last, a failing
// one); Python then builds the RobotState from `state()` and decides whether to go on. The
// failure details (their wording) stay in Python: the loop reports a reason code and numbers.
//
// A robot with K reaction wheels (joints of the carrier after the arm's n): θ, θ̇ are every
// joint's, G and J* have n + K columns, and each segment's attitude control (off, hold, slew;
// services/kinematics/attitude.py, its oracle) is begun at the segment's first control step
// with the carrier's rotation there: the wheel rates θ̇_w = B θ̇_m + c, the arm tracking with
// J*_m + J*_w B, the wheels' speed and torque limits, and a restabilize's settling (the mission
// ends at the settled step's state). Python feeds the summary's phases (PhaseLog) from the
// states and `segment_starts()`.

#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/spatial/explog.hpp>

#include <Eigen/Dense>
#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <type_traits>
#include <variant>
#include <vector>

#include "floats.hpp"
#include "lu6.hpp"
#include "nogil.hpp"

namespace bp = boost::python;
using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
// The 6×6 LUs of every step (the centroidal map's base block at the step's middle and end, the
// arm's J*): lu6.hpp, Eigen's partial-pivoting arithmetic without its generic code (the same
// factors and solves, float for float; docs/decisions/0048).
using pinocchio::SE3;

namespace {

// ---- time scalings: services/planner/profiles.py -------------------------------------------

struct Profile3 {
  double s, ds, dds;
};

Profile3 quintic(double tau) {
  if (tau <= 0.0) return {0.0, 0.0, 0.0};
  if (tau >= 1.0) return {1.0, 0.0, 0.0};
  const double t2 = tau * tau;
  const double t3 = t2 * tau;
  return {t3 * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * tau + t2),
          60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2)};
}

Profile3 quintic_in_time(double t, double duration, double total = 1.0) {
  const Profile3 q = quintic(t / duration);
  return {total * q.s, total * q.ds / duration, total * q.dds / (duration * duration)};
}

Profile3 blend_in(double t, double tb, double rate) {
  const double u = t / tb;
  const double u2 = u * u;
  return {rate * tb * (u2 * u - 0.5 * u2 * u2), rate * (3.0 * u2 - 2.0 * u2 * u),
          rate / tb * (6.0 * u - 6.0 * u2)};
}

Profile3 trapezoid_angle(double t, double duration, double total, double blend) {
  if (t <= 0.0) return {0.0, 0.0, 0.0};
  if (t >= duration) return {total, 0.0, 0.0};
  const double tb = blend * duration;
  const double rate = total / (duration - tb);
  if (t < tb) return blend_in(t, tb, rate);
  if (t <= duration - tb) return {rate * tb / 2.0 + rate * (t - tb), rate, 0.0};
  const Profile3 a = blend_in(duration - t, tb, rate);
  return {total - a.s, a.ds, -a.dds};
}

// Python's float floor division (CPython's float_floor_div), so a joint path's piece index is
// the oracle's at exact multiples of the step too.
double py_floordiv(double vx, double wx) {
  double mod = std::fmod(vx, wx);
  double div = (vx - mod) / wx;
  if (mod != 0.0) {
    if ((wx < 0) != (mod < 0)) div -= 1.0;
  }
  double floordiv;
  if (div != 0.0) {
    floordiv = std::floor(div);
    if (div - floordiv > 0.5) floordiv += 1.0;
  } else {
    floordiv = std::copysign(0.0, vx / wx);
  }
  return floordiv;
}

// ---- the configuration's reader: the one place the loop touches Python's dict --------------
//
// Simulation._native_config (services/kinematics/simulation.py) builds the dict, with each
// part from its Python Part's arrays(); read_config turns it into a LoopConfig once, before the
// loop is built, so a wrong or missing key is a Python error naming it ("parts[2].angle:
// expected a float, not str") and the loop itself never looks a key up.

// Where a value sits in the configuration. Spelt out only for an error: reading a long joint
// path builds no strings.
struct Where {
  const Where* up = nullptr;
  const char* key = nullptr;  // a dict's key, or else
  long index = -1;            // a sequence's index

  Where at(const char* k) const { return {this, k, -1}; }
  Where at(long i) const { return {this, nullptr, i}; }
  std::string str() const {
    std::string s = up != nullptr ? up->str() : std::string();
    if (key != nullptr) {
      if (!s.empty()) s += '.';
      s += key;
    } else if (index >= 0) {
      s += '[' + std::to_string(index) + ']';
    }
    return s;
  }
};

[[noreturn]] void raise(PyObject* type, const Where& w, const std::string& what) {
  PyErr_SetString(type, ("mission loop: " + w.str() + ": " + what).c_str());
  bp::throw_error_already_set();
  throw std::logic_error("unreachable");  // throw_error_already_set always throws
}

std::string type_of(const bp::object& o) { return Py_TYPE(o.ptr())->tp_name; }

double real(const bp::object& o, const Where& w) {
  // bp::extract<double> takes what the loop always took: a float (numpy's float64 is one) or
  // an int.
  bp::extract<double> x(o);
  if (!x.check()) raise(PyExc_TypeError, w, "expected a float, not " + type_of(o));
  return x();
}

long integer(const bp::object& o, const Where& w) {
  bp::extract<long> x(o);
  if (PyBool_Check(o.ptr()) || !x.check())
    raise(PyExc_TypeError, w, "expected an int, not " + type_of(o));
  return x();
}

bool flag(const bp::object& o, const Where& w) {
  if (!PyBool_Check(o.ptr())) raise(PyExc_TypeError, w, "expected a bool, not " + type_of(o));
  return o.ptr() == Py_True;
}

std::string text(const bp::object& o, const Where& w) {
  if (!PyUnicode_Check(o.ptr())) raise(PyExc_TypeError, w, "expected a str, not " + type_of(o));
  return bp::extract<std::string>(o);
}

// Any sequence (a list, a tuple, a numpy array's rows), not a str.
long length(const bp::object& o, const Where& w) {
  const bool sequence = PySequence_Check(o.ptr()) && !PyUnicode_Check(o.ptr());
  const Py_ssize_t n = sequence ? PySequence_Size(o.ptr()) : -1;
  if (n < 0) {
    PyErr_Clear();
    raise(PyExc_TypeError, w, "expected a sequence, not " + type_of(o));
  }
  return static_cast<long>(n);
}

bp::object item(const bp::object& o, long i, const Where& w) {
  PyObject* x = PySequence_GetItem(o.ptr(), static_cast<Py_ssize_t>(i));
  if (x == nullptr) {
    PyErr_Clear();
    raise(PyExc_TypeError, w.at(i), "not an item of its " + type_of(o));
  }
  return bp::object(bp::handle<>(x));
}

// `size` floats (any number with a negative size).
VectorXd floats(const bp::object& o, const Where& w, long size = -1) {
  const long n = length(o, w);
  if (size >= 0 && n != size)
    raise(PyExc_ValueError, w,
          "expected " + std::to_string(size) + " floats, got " + std::to_string(n));
  VectorXd v(n);
  for (long i = 0; i < n; ++i) v[i] = real(item(o, i, w), w.at(i));
  return v;
}

// Row by row, from any nested sequence (a numpy array or lists): `count` rows (any number with
// a negative count) of `cols` floats.
MatrixXd rows(const bp::object& o, const Where& w, long cols, long count = -1) {
  const long n = length(o, w);
  if (count >= 0 && n != count)
    raise(PyExc_ValueError, w,
          "expected " + std::to_string(count) + " rows, got " + std::to_string(n));
  MatrixXd m(n, cols);
  for (long i = 0; i < n; ++i) m.row(i) = floats(item(o, i, w), w.at(i), cols).transpose();
  return m;
}

// One dict of the configuration, where it sits, and the arm's joint count (what every joint
// array must have).
class Fields {
 public:
  Fields(const bp::object& d, const Where& w, long joints) : d_(d), where_(w), joints_(joints) {
    if (!PyDict_Check(d.ptr())) raise(PyExc_TypeError, w, "expected a dict, not " + type_of(d));
  }

  bp::object operator[](const char* key) const {
    PyObject* x = PyDict_GetItemString(d_.ptr(), key);  // borrowed
    if (x == nullptr) raise(PyExc_KeyError, at(key), "missing");
    return bp::object(bp::handle<>(bp::borrowed(x)));
  }
  Where at(const char* key) const { return where_.at(key); }
  long joints() const { return joints_; }

  double real(const char* key) const { return ::real((*this)[key], at(key)); }
  long integer(const char* key) const { return ::integer((*this)[key], at(key)); }
  bool flag(const char* key) const { return ::flag((*this)[key], at(key)); }
  std::string text(const char* key) const { return ::text((*this)[key], at(key)); }
  Vector3d vector3(const char* key) const { return floats((*this)[key], at(key), 3); }
  Matrix3d matrix3(const char* key) const { return rows((*this)[key], at(key), 3, 3); }
  // One value per joint of the arm.
  VectorXd joint_values(const char* key) const {
    const bp::object o = (*this)[key];
    const long n = length(o, at(key));
    if (n != joints_)
      raise(PyExc_ValueError, at(key),
            "expected " + std::to_string(joints_) + " floats, one per joint of the arm, got " +
                std::to_string(n));
    return floats(o, at(key), joints_);
  }
  // Rows of one value per joint.
  MatrixXd joint_rows(const char* key) const { return rows((*this)[key], at(key), joints_); }
  std::vector<long> integers(const char* key) const {
    const bp::object o = (*this)[key];
    const long n = length(o, at(key));
    std::vector<long> out;
    for (long i = 0; i < n; ++i) out.push_back(::integer(item(o, i, at(key)), at(key).at(i)));
    return out;
  }

 private:
  bp::object d_;
  Where where_;
  long joints_;
};

// ---- the segment kinds: one Part per planned type (services/messages/segments/) ------------
//
// Each is the planned segment's numbers as its Python Part's arrays() writes them (`read`, at
// the boundary) and its reference evaluator (`target`, at t local to the segment, clamped to
// [0, duration]; the Python Part's target() is its oracle). A kind that plans to another kind's
// type (an approach plans to a line or a joint path) has none of its own. A new planned type:
// its struct here, with `kind` (its arrays()' "kind") and these two, and its name in
// SegmentPart below.

struct Target {
  bool joint = false;  // a joint-space target: q is set, p and r are not
  Vector3d p;
  Matrix3d r;
  VectorXd q;
  // The oracle's `r_next is r_ref`: a part that returns its one fixed rotation object says so
  // (fixed_rotation), and MissionLoop::target adds which part it is.
  bool fixed_rotation = false;
  int fixed_rotation_of = -1;
  // The oracle's (None, None, None): a restabilize whose joints are not taken yet. Only ever
  // the next step's target (its first step takes them), where it gives no feedforward.
  bool none = false;
};

// segments/line.py: p0 + s dp, R0 Exp(s w), quintic s.
struct LinePart {
  static constexpr const char* kind = "line";
  Vector3d p0, dp, w;
  Matrix3d r0;
  bool turns = false;

  static LinePart read(const Fields& f) {
    return {f.vector3("p0"), f.vector3("dp"), f.vector3("w"), f.matrix3("r0"), f.flag("turns")};
  }

  Target target(double t, double duration) const {
    Target out;
    const double s = quintic_in_time(t, duration).s;
    if (turns) {
      out.r = r0 * pinocchio::exp3(Vector3d(s * w));
    } else {
      out.r = r0;
      out.fixed_rotation = true;
    }
    out.p = p0 + s * dp;
    return out;
  }
};

// segments/circle.py: c + cos θ e1 + sin θ e2 at a fixed orientation, θ = sign · the profile.
struct CirclePart {
  static constexpr const char* kind = "circle";
  enum class Profile { quintic, trapezoid };
  Vector3d c, e1, e2;
  Matrix3d rot;
  Profile profile = Profile::quintic;
  double angle = 0.0, blend = 0.0, sign = 1.0;

  static Profile read_profile(const Fields& f) {
    const std::string profile = f.text("profile");
    if (profile != "quintic" && profile != "trapezoid")
      raise(PyExc_ValueError, f.at("profile"),
            "expected 'quintic' or 'trapezoid', not '" + profile + "'");
    return profile == "trapezoid" ? Profile::trapezoid : Profile::quintic;
  }

  static CirclePart read(const Fields& f) {
    return {f.vector3("c"), f.vector3("e1"), f.vector3("e2"), f.matrix3("rot"), read_profile(f),
            f.real("angle"), f.real("blend"), f.real("sign")};
  }

  Target target(double t, double duration) const {
    Target out;
    const Profile3 a = profile == Profile::trapezoid ? trapezoid_angle(t, duration, angle, blend)
                                                     : quintic_in_time(t, duration, angle);
    const double th = sign * a.s;
    const double co = std::cos(th), si = std::sin(th);
    for (int j = 0; j < 3; ++j) out.p[j] = c[j] + co * e1[j] + si * e2[j];
    out.r = rot;
    out.fixed_rotation = true;
    return out;
  }
};

// segments/coverage.py: lines one after another, each quintic over its own time (a LinePart),
// piece k over [ends[k-1], ends[k]) of the segment (ends[-1] = 0); past the last end, its end.
struct PathPart {
  static constexpr const char* kind = "path";
  std::vector<LinePart> pieces;
  std::vector<double> ends;

  static PathPart read(const Fields& f) {
    PathPart out;
    const VectorXd e = floats(f["ends"], f.at("ends"));
    const bp::object ps = f["pieces"];
    const long n = length(ps, f.at("pieces"));
    if (n == 0 || n != e.size())
      raise(PyExc_ValueError, f.at("pieces"),
            "expected one piece per end (" + std::to_string(e.size()) + "), got " +
                std::to_string(n));
    const Where along = f.at("pieces");  // outlives the Where of each piece (its parent)
    for (long i = 0; i < n; ++i) {
      const Where w = along.at(i);
      out.pieces.push_back(LinePart::read(Fields(item(ps, i, w), w, f.joints())));
      const double before = i == 0 ? 0.0 : e[i - 1];
      if (!(e[i] > before)) raise(PyExc_ValueError, f.at("ends").at(i), "ends must increase");
    }
    out.ends.assign(e.data(), e.data() + n);
    return out;
  }

  Target target(double t, double) const {
    const long n = static_cast<long>(ends.size());
    const long k = std::min(static_cast<long>(std::upper_bound(ends.begin(), ends.end(), t) -
                                              ends.begin()), n - 1);
    const double start = k == 0 ? 0.0 : ends[k - 1];
    return pieces[k].target(std::min(t - start, ends[k] - start), ends[k] - start);
  }
};

// segments/hold.py: the pose, or the joints after a joint path (q is None otherwise).
struct HoldPart {
  static constexpr const char* kind = "hold";
  Vector3d p;
  Matrix3d r;
  std::optional<VectorXd> q;

  static HoldPart read(const Fields& f) {
    HoldPart h{f.vector3("p"), f.matrix3("r"), std::nullopt};
    if (!f["q"].is_none()) h.q = f.joint_values("q");
    return h;
  }

  Target target(double, double) const {
    Target out;
    if (q) {
      out.joint = true;
      out.q = *q;
    } else {
      out.p = p;
      out.r = r;
      out.fixed_rotation = true;
    }
    return out;
  }
};

// segments/joints.py: quintic from waypoint to waypoint, one every `step` seconds.
struct JointsPart {
  static constexpr const char* kind = "joints";
  MatrixXd waypoints;  // one row a waypoint
  double step = 0.0;

  static JointsPart read(const Fields& f) {
    JointsPart j{f.joint_rows("waypoints"), f.real("step")};
    if (j.waypoints.rows() < 2) raise(PyExc_ValueError, f.at("waypoints"), "fewer than 2 points");
    if (!(j.step > 0.0)) raise(PyExc_ValueError, f.at("step"), "expected a positive step");
    return j;
  }

  Target target(double t, double) const {
    Target out;
    const long count = waypoints.rows();
    const long k = std::min(static_cast<long>(py_floordiv(t, step)), count - 2);
    const double s = quintic_in_time(t - static_cast<double>(k) * step, step).s;
    out.joint = true;
    out.q = waypoints.row(k).transpose() + s * (waypoints.row(k + 1) - waypoints.row(k)).transpose();
    return out;
  }
};

// segments/stow.py: start + s (goal − start), s of a rest-to-rest profile from 0 to 1. The start
// is the plan's, or (start None there) the joints the loop gives `begin` at the segment's first
// control step; until then the target is NaN joints, which no step uses.
struct StowPart {
  static constexpr const char* kind = "stow";
  VectorXd goal;
  std::optional<VectorXd> start, delta;
  CirclePart::Profile profile = CirclePart::Profile::quintic;
  double blend = 0.0;

  static StowPart read(const Fields& f) {
    StowPart s{f.joint_values("goal"), std::nullopt, std::nullopt, CirclePart::read_profile(f),
               f.real("blend")};
    if (!f["start"].is_none()) s.begin(f.joint_values("start"));
    return s;
  }

  // A part may take the joints at its start (MissionLoop's start steps): this one does.
  void begin(const VectorXd& joints) {
    start = joints;
    delta = goal - joints;
  }

  Target target(double t, double duration) const {
    Target out;
    out.joint = true;
    if (!start) {
      out.q = VectorXd::Constant(goal.size(), std::numeric_limits<double>::quiet_NaN());
      return out;
    }
    const double s = profile == CirclePart::Profile::trapezoid
                         ? trapezoid_angle(t, duration, 1.0, blend).s
                         : quintic_in_time(t, duration, 1.0).s;
    out.q = *start + s * *delta;
    return out;
  }
};

// None (NaN here) or a float.
double optional_real(const Fields& f, const char* key) {
  const bp::object o = f[key];
  return o.is_none() ? std::numeric_limits<double>::quiet_NaN() : real(o, f.at(key));
}

// segments/restabilize.py: the arm's joints held, the plan's or (q None there) those the loop
// gives `begin` at the segment's first control step; the attitude's goal is the segment's
// (AttitudeSpec), its tolerances and optional limits are here.
struct RestabilizePart {
  static constexpr const char* kind = "restabilize";
  std::optional<VectorXd> q;
  double tolerance = 0.0, rate_tolerance = 0.0;  // rad, rad/s
  double max_rate = 0.0, max_accel = 0.0;  // rad/s, rad/s²; NaN: None (the wheels' limits)

  static RestabilizePart read(const Fields& f) {
    RestabilizePart r;
    if (!f["q"].is_none()) r.q = f.joint_values("q");
    r.tolerance = f.real("tolerance");
    r.rate_tolerance = f.real("rate_tolerance");
    r.max_rate = optional_real(f, "max_rate");
    r.max_accel = optional_real(f, "max_accel");
    return r;
  }

  void begin(const VectorXd& joints) { q = joints; }

  Target target(double, double) const {
    Target out;
    out.joint = true;
    if (q)
      out.q = *q;
    else
      out.none = true;
    return out;
  }
};

using SegmentPart =
    std::variant<LinePart, CirclePart, HoldPart, JointsPart, StowPart, RestabilizePart, PathPart>;

// Whether a part takes the joints at its start (has begin(joints)).
template <typename P, typename = void>
struct TakesJoints : std::false_type {};
template <typename P>
struct TakesJoints<P, std::void_t<decltype(std::declval<P&>().begin(std::declval<const VectorXd&>()))>>
    : std::true_type {};

template <std::size_t... I>
std::string kind_names(std::index_sequence<I...>) {
  std::string s;
  ((s += (I == 0 ? "" : ", "), s += std::variant_alternative_t<I, SegmentPart>::kind), ...);
  return s;
}

// The alternative of SegmentPart whose `kind` the part's "kind" names.
template <std::size_t I = 0>
SegmentPart read_part(const std::string& kind, const Fields& f) {
  if constexpr (I < std::variant_size_v<SegmentPart>) {
    using P = std::variant_alternative_t<I, SegmentPart>;
    if (kind == P::kind) return P::read(f);
    return read_part<I + 1>(kind, f);
  } else {
    raise(PyExc_ValueError, f.at("kind"),
          "unknown segment kind '" + kind + "' (the compiled loop has " +
              kind_names(std::make_index_sequence<std::variant_size_v<SegmentPart>>()) + ")");
  }
}

// A planned segment's attitude control (segments/attitude.py): off, hold, or slew to `goal`
// (world; the planned slew_to x, y, z, w as Eigen's, and services.geometry's, matrix).
struct AttitudeSpec {
  enum class Mode { off, hold, slew };
  Mode mode = Mode::off;
  Matrix3d goal = Matrix3d::Identity();

  static AttitudeSpec read(const Fields& f) {
    AttitudeSpec a;
    const std::string mode = f.text("attitude");
    if (mode == "hold")
      a.mode = Mode::hold;
    else if (mode == "slew")
      a.mode = Mode::slew;
    else if (mode != "off")
      raise(PyExc_ValueError, f.at("attitude"),
            "expected 'off', 'hold' or 'slew', not '" + mode + "'");
    const bp::object to = f["slew_to"];
    if (!to.is_none()) {
      const VectorXd q = floats(to, f.at("slew_to"), 4);
      a.goal = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).toRotationMatrix();
    } else if (a.mode == Mode::slew) {
      raise(PyExc_ValueError, f.at("slew_to"), "a slew needs its goal");
    }
    return a;
  }
};

// One planned segment: when it runs, its kind's part, and its attitude control.
struct Segment {
  double t0 = 0.0, duration = 0.0;
  SegmentPart part;
  AttitudeSpec attitude;
};

// Everything the loop runs from, as Simulation._native_config gives it.
struct LoopConfig {
  int ee_frame_id = 0;
  double rate = 0.0;  // control steps per second
  double kp = 0.0, ko = 0.0;  // position and orientation gains
  double damping = 0.0, threshold = 0.0;  // damped least squares below σ_min = threshold
  double bound_pos = 0.0, bound_rot = 0.0;  // the tracking bounds (m, rad)
  long steps_total = 0, decimation = 1;  // a state every `decimation` steps
  VectorXd lower, upper, rate_limit, effort_limit;  // per joint of the arm
  VectorXd joints0;
  // The reaction wheels (none: 0), joints of the model after the arm's n: θ, θ̇ are every
  // joint's, n + K. Their top speeds and torques; the attitude control's gain and margin.
  long n = 0, wheels = 0;
  VectorXd wheel_rate_limit, wheel_effort_limit;
  double gain_attitude = 0.0, wheel_margin = 1.0;
  SE3 base0 = SE3::Identity();
  std::vector<long> snapshot_steps;  // the steps at which the summary's snapshots are taken
  std::vector<Segment> parts;  // in time order
  // (step, part): the part takes the joints it starts from at that control step (its first);
  // in step order (CompiledPlan.start_steps).
  std::vector<std::pair<long, long>> start_steps;
};

// Every joint of the model, the arm's then the wheels': 1-DOF each.
long all_joints(const pinocchio::Model& model) {
  const long n = model.nv - 6;
  if (model.nq != 7 + n) throw std::invalid_argument("mission loop: the arm's joints must be 1-DOF");
  return n;
}

LoopConfig read_config(const bp::dict& d, const pinocchio::Model& model) {
  LoopConfig c;
  // The wheels first: the arm's joints, what every joint array has, are the model's others.
  c.wheels = Fields(d, Where(), 0).integer("wheels");
  const long joints = all_joints(model);
  if (c.wheels < 0 || c.wheels > joints)
    raise(PyExc_ValueError, Where().at("wheels"),
          "expected 0 to " + std::to_string(joints) + " (the model's joints)");
  c.n = joints - c.wheels;
  const Fields f(d, Where(), c.n);
  const long frame = f.integer("ee_frame_id");
  if (frame < 0 || frame >= model.nframes)
    raise(PyExc_ValueError, f.at("ee_frame_id"),
          std::to_string(frame) + " is not a frame of the model");
  c.ee_frame_id = static_cast<int>(frame);
  c.rate = f.real("rate");
  if (!(c.rate > 0.0)) raise(PyExc_ValueError, f.at("rate"), "expected a positive rate");
  c.kp = f.real("kp");
  c.ko = f.real("ko");
  c.damping = f.real("damping");
  c.threshold = f.real("threshold");
  c.bound_pos = f.real("bound_pos");
  c.bound_rot = f.real("bound_rot");
  c.steps_total = f.integer("steps_total");
  if (c.steps_total < 0) raise(PyExc_ValueError, f.at("steps_total"), "expected at least 0");
  c.decimation = f.integer("decimation");
  if (c.decimation < 1) raise(PyExc_ValueError, f.at("decimation"), "expected at least 1");
  c.lower = f.joint_values("lower");
  c.upper = f.joint_values("upper");
  c.rate_limit = f.joint_values("rate_limit");
  c.effort_limit = f.joint_values("effort_limit");
  c.joints0 = f.joint_values("joints0");
  c.base0 = SE3(f.matrix3("base0_rotation"), f.vector3("base0_translation"));
  c.wheel_rate_limit = floats(f["wheel_rate_limit"], f.at("wheel_rate_limit"), c.wheels);
  c.wheel_effort_limit = floats(f["wheel_effort_limit"], f.at("wheel_effort_limit"), c.wheels);
  c.gain_attitude = f.real("gain_attitude");
  c.wheel_margin = f.real("wheel_margin");
  c.snapshot_steps = f.integers("snapshot_steps");
  const bp::object parts = f["parts"];
  const Where at = f.at("parts");
  const long count = length(parts, at);
  if (count == 0) raise(PyExc_ValueError, at, "a plan without segments");
  for (long i = 0; i < count; ++i) {
    const Where wi = at.at(i);
    const Fields p(item(parts, i, at), wi, f.joints());
    const std::string kind = p.text("kind");
    const double t0 = p.real("t0"), duration = p.real("duration");
    c.parts.push_back(Segment{t0, duration, read_part(kind, p), AttitudeSpec::read(p)});
    if (c.wheels == 0 && c.parts.back().attitude.mode != AttitudeSpec::Mode::off)
      raise(PyExc_ValueError, wi.at("attitude"), "needs reaction wheels, and the robot has none");
  }
  const bp::object starts = f["start_steps"];
  const Where ws = f.at("start_steps");
  const long n_starts = length(starts, ws);
  for (long i = 0; i < n_starts; ++i) {
    const Where wi = ws.at(i);
    const bp::object pair = item(starts, i, ws);
    if (length(pair, wi) != 2) raise(PyExc_ValueError, wi, "expected (step, part)");
    const long step = integer(item(pair, 0, wi), wi.at(0L));
    const long part = integer(item(pair, 1, wi), wi.at(1L));
    if (part < 0 || part >= count) raise(PyExc_ValueError, wi.at(1L), "not a part of the plan");
    const bool takes = std::visit(
        [](const auto& x) { return TakesJoints<std::decay_t<decltype(x)>>::value; },
        c.parts[part].part);
    if (!takes)
      raise(PyExc_ValueError, wi.at(1L),
            "parts[" + std::to_string(part) + "] takes no joints at its start");
    if (!c.start_steps.empty() && step <= c.start_steps.back().first)
      raise(PyExc_ValueError, wi.at(0L), "the steps are not in increasing order");
    c.start_steps.emplace_back(step, part);
  }
  return c;
}

// ---- small helpers --------------------------------------------------------------------------

// services.geometry.matrix_to_quaternion: Eigen's Shepperd, normalised in numpy's order, w ≥ 0.
void matrix_to_quaternion(const Matrix3d& m, double* out) {
  double q[4];
  double t = m(0, 0) + (m(1, 1) + m(2, 2));
  if (t > 0.0) {
    t = std::sqrt(t + 1.0);
    const double w = 0.5 * t;
    t = 0.5 / t;
    q[0] = (m(2, 1) - m(1, 2)) * t;
    q[1] = (m(0, 2) - m(2, 0)) * t;
    q[2] = (m(1, 0) - m(0, 1)) * t;
    q[3] = w;
  } else {
    int i = m(1, 1) > m(0, 0) ? 1 : 0;
    if (m(2, 2) > m(i, i)) i = 2;
    const int j = (i + 1) % 3, k = (i + 2) % 3;
    t = std::sqrt(m(i, i) - m(j, j) - m(k, k) + 1.0);
    q[i] = 0.5 * t;
    t = 0.5 / t;
    q[3] = (m(k, j) - m(j, k)) * t;
    q[j] = (m(j, i) + m(i, j)) * t;
    q[k] = (m(k, i) + m(i, k)) * t;
  }
  double n = std::sqrt((q[0] * q[0] + q[2] * q[2]) + (q[1] * q[1] + q[3] * q[3]));
  if (q[3] < 0.0) n = -n;
  for (int a = 0; a < 4; ++a) out[a] = q[a] / n;
}

// services.floating.maps.magnus4, the same operations in the same order.
Vector6d magnus4(const Vector6d& a, const Vector6d& m, const Vector6d& b, double dt) {
  const double c1 = dt / 6.0, c2 = dt * dt / 12.0;
  Vector6d x;
  x[0] = c1 * (a[0] + 4.0 * m[0] + b[0]) + c2 * (a[4] * b[2] - a[5] * b[1] + a[1] * b[5] - a[2] * b[4]);
  x[1] = c1 * (a[1] + 4.0 * m[1] + b[1]) + c2 * (a[5] * b[0] - a[3] * b[2] + a[2] * b[3] - a[0] * b[5]);
  x[2] = c1 * (a[2] + 4.0 * m[2] + b[2]) + c2 * (a[3] * b[1] - a[4] * b[0] + a[0] * b[4] - a[1] * b[3]);
  x[3] = c1 * (a[3] + 4.0 * m[3] + b[3]) + c2 * (a[4] * b[5] - a[5] * b[4]);
  x[4] = c1 * (a[4] + 4.0 * m[4] + b[4]) + c2 * (a[5] * b[3] - a[3] * b[5]);
  x[5] = c1 * (a[5] + 4.0 * m[5] + b[5]) + c2 * (a[3] * b[4] - a[4] * b[3]);
  return x;
}

template <typename Lu>
bool lu_ok(const Lu& lu) {
  const auto d = lu.matrixLU().diagonal();
  for (Eigen::Index i = 0; i < d.size(); ++i)
    if (d[i] == 0.0) return false;
  return true;
}

// Failure codes, the reasons' order of services/kinematics/simulation.py's checks.
enum Failure { none = 0, internal = 1, tracking = 2, singular = 3, rate_limit = 4,
               joint_limit = 5, torque_limit = 6, wheel_saturated = 7, wheel_torque_limit = 8,
               not_settled = 9 };

// numpy.linalg.pinv (its default rcond 1e-15): V diag(1/σ) Uᵀ from the thin SVD, the singular
// values at or below 1e-15 σ_max dropped. Eigen's SVD, not LAPACK's: the same to round-off.
template <typename M>
MatrixXd pinv_of(const M& a) {
  const Eigen::JacobiSVD<M> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto& s = svd.singularValues();
  const double cutoff = s.size() > 0 ? 1e-15 * s.maxCoeff() : 0.0;
  VectorXd inv(s.size());
  for (Eigen::Index i = 0; i < s.size(); ++i) inv[i] = s[i] > cutoff ? 1.0 / s[i] : 0.0;
  return svd.matrixV() * (inv.asDiagonal() * svd.matrixU().transpose());
}

// G_ωw⁺ (3 × K): three wheels, the usual, through the fixed-size SVD (several times faster).
template <typename A>
MatrixXd pinv(const A& a) {
  if (a.cols() == 3) return pinv_of(Matrix3d(a));
  return pinv_of(MatrixXd(a));
}

// The quintic's peak d²s/dτ² (attitude.py QUINTIC_PEAK_ACCEL).
const double kQuinticPeakAccel = 10.0 / std::sqrt(3.0);

// attitude.py Slew: an eigen-axis rest-to-rest slew from r0 by `angle` about `axis` (body frame
// at the start) over `duration`; none (a hold) when the duration is 0.
struct Slew {
  Matrix3d r0 = Matrix3d::Identity();
  Vector3d axis = Vector3d::UnitX();
  double angle = 0.0, duration = 0.0;

  // Slew.between.
  static Slew between(const Matrix3d& r0, const Matrix3d& goal, double max_rate,
                      double max_accel) {
    Slew out;
    out.r0 = r0;
    const Vector3d w = pinocchio::log3(Matrix3d(r0.transpose() * goal));
    const double angle = w.norm();
    if (angle < 1e-15) return out;
    out.axis = w / angle;
    out.angle = angle;
    out.duration = std::max(1.875 * angle / max_rate, std::sqrt(kQuinticPeakAccel * angle / max_accel));
    return out;
  }

  Matrix3d goal() const { return r0 * pinocchio::exp3(Vector3d(angle * axis)); }

  // R_r(t) (Slew.at's first).
  Matrix3d at(double t) const {
    if (duration <= 0.0) return r0;
    const double s = quintic_in_time(std::min(std::max(t, 0.0), duration), duration, angle).s;
    return r0 * pinocchio::exp3(Vector3d(s * axis));
  }
};

class MissionLoop {
 public:
  // Python's entry: the configuration is read here, whole, before anything is built.
  MissionLoop(const pinocchio::Model& model, const bp::dict& config)
      : MissionLoop(model, read_config(config, model)) {}

  MissionLoop(const pinocchio::Model& model, LoopConfig config)
      : cfg_(std::move(config)), model_(model), dyn_(model), data_(model), twist_(model),
        mom_(model), dyn_data_(model) {
    dyn_.gravity.setZero();  // in free fall: no gravity to hold
    dyn_data_ = pinocchio::Data(dyn_);
    nj_ = all_joints(model_);
    n_ = cfg_.n;
    k_wheels_ = cfg_.wheels;
    if (n_ + k_wheels_ != nj_) throw std::invalid_argument("mission loop: the model's joints moved");
    dt_ = 1.0 / cfg_.rate;  // the oracle's dt, the same float
    theta_ = VectorXd::Zero(nj_);  // the arm's, then the wheels' at 0 (Robot.padded)
    theta_.head(n_) = cfg_.joints0;
    x_ = cfg_.base0;
    last_base_ = x_;
    parts_ = cfg_.parts;
    for (const Segment& s : parts_) starts_.push_back(s.t0);

    inv_limit_ = cfg_.rate_limit.cwiseInverse();
    max_step_ = dt_ * cfg_.rate_limit;
    q_ = pinocchio::neutral(model_);
    q_twist_ = q_;
    q_dyn_ = pinocchio::neutral(dyn_);
    jac_ = MatrixXd::Zero(6, model_.nv);
    theta_next_ = theta_mid_ = VectorXd::Zero(nj_);
    rhs6_ = VectorXd::Zero(6);
    prev_rates_ = VectorXd::Zero(nj_);
    rates_ = VectorXd::Zero(nj_);
    wb_ = MatrixXd::Zero(k_wheels_, n_);
    wc_ = held_ = VectorXd::Zero(k_wheels_);
    state_ = VectorXd::Zero(state_size());

    terms(theta_);  // G, J*, the probe placement at θ0
    com0_ = x_.act(Vector3d(data_.com[0]));
    q_min_ = theta_.head(n_);
    q_max_ = theta_.head(n_);
    tau_peak_ = VectorXd::Zero(n_);
    tau_peak_t_ = VectorXd::Zero(n_);
    ref_ = target(0.0);
  }

  // Runs control steps until a state is due, and returns: 0, a state is ready (state()) and the
  // mission goes on at the next call; 1, a state is ready and it is the mission's last (its end,
  // or a failure: failure()); -1, the mission had ended already. The step after a state is
  // finished at the next call, as the oracle's generator finishes it after its `yield`: a
  // consumer that stops there leaves the loop where the state was.
  int advance() {
    const NoGil unlocked;  // pure C++ to the next state
    starts_out_.clear();
    if (done_) return -1;
    if (pending_) {
      pending_ = false;
      finish_step();
      if (done_) return 1;
    }
    while (k_ <= cfg_.steps_total) {
      begin_step();
      Step& c = ctx_;
      if (k_ % cfg_.decimation == 0 || c.last || c.failing || settled_) {
        if (std::isnan(c.sigma)) {
          c.sigma = sigma_min();
          min_sigma_ = std::min(min_sigma_, c.sigma);
        }
        torques(c.t);
        c.failing = c.failing || failure_ != none;
        write_state();
        t_reached_ = c.t;
        if (c.last || c.failing || settled_) {
          done_ = true;
          return 1;
        }
        pending_ = true;
        return 0;
      }
      t_reached_ = c.t;
      finish_step();
      if (done_) return 1;
    }
    done_ = true;  // not reached: the last step always gives a state
    return -1;
  }

  // The state last written: [k, t, base xyz, base quat (xyzw), base twist (6), q (n), q̇ (n),
  // probe xyz, probe quat, reference xyz, reference quat, err_pos, err_rot, momentum (6),
  // CoM (3), σ_min, rate_limited, τ (n)], and with K reaction wheels [their angles (K), rates
  // (K), torques (K), whether the attitude control is on (1 or 0), its error (rad)].
  VectorXd state() const { return state_; }

  // The base's placement at the state last written (a 4×4 matrix: the summary's phases take it
  // whole, not through the quaternion).
  MatrixXd base() const { return MatrixXd(state_base_.toHomogeneousMatrix()); }

  // The segments whose attitude control began at a control step of the last advance() (a
  // robot with wheels: every segment, at its first step), in order: (segment, t, the base's
  // 4×4 placement there), what PhaseLog.begin takes.
  bp::list segment_starts() const {
    bp::list out;
    for (const auto& s : starts_out_)
      out.append(bp::make_tuple(s.segment, s.t, MatrixXd(s.base.toHomogeneousMatrix())));
    return out;
  }
  bp::tuple seq_t() const { return bp::make_tuple(state_[0], state_[1]); }

  // The state as the bus carries it: the bytes pydantic's serializer writes for the RobotState
  // Python builds from state() (services.kinematics.simulation; encode(state) is the oracle).
  // head: b'{"mission_id":"<id>","seq":', segment: the segment's label in JSON.
  bp::object state_line(const bp::object& head, const bp::object& segment) const {
    char* data = nullptr;
    Py_ssize_t size = 0;
    std::string out;
    out.reserve(static_cast<size_t>(900 + 120 * n_));
    if (PyBytes_AsStringAndSize(head.ptr(), &data, &size) != 0) bp::throw_error_already_set();
    out.append(data, static_cast<size_t>(size));
    const double* v = state_.data();
    out += std::to_string(static_cast<long long>(v[0]));
    long at = 1;
    auto one = [&](const char* key) {
      out += key;
      floats::append_json(out, v[at++]);
    };
    auto many = [&](const char* key, long count) {
      out += key;
      out += '[';
      for (long i = 0; i < count; ++i) {
        if (i) out += ',';
        floats::append_json(out, v[at++]);
      }
      out += ']';
    };
    one(",\"t\":");
    many(",\"base\":{\"position\":", 3);
    many(",\"quaternion\":", 4);
    out += '}';
    many(",\"base_twist\":", 6);
    many(",\"q\":", n_);
    many(",\"dq\":", n_);
    many(",\"ee\":{\"position\":", 3);
    many(",\"quaternion\":", 4);
    out += '}';
    many(",\"ee_ref\":{\"position\":", 3);
    many(",\"quaternion\":", 4);
    out += '}';
    one(",\"err_pos\":");
    one(",\"err_rot\":");
    many(",\"momentum\":", 6);
    many(",\"com\":", 3);
    one(",\"sigma_min\":");
    out += v[at++] > 0.0 ? ",\"rate_limited\":true" : ",\"rate_limited\":false";
    out += ",\"segment\":";
    if (PyBytes_AsStringAndSize(segment.ptr(), &data, &size) != 0) bp::throw_error_already_set();
    out.append(data, static_cast<size_t>(size));
    many(",\"tau\":", n_);
    if (k_wheels_ > 0) {  // RobotState's wheel fields: left out of the JSON while empty/None
      many(",\"wheels\":", k_wheels_);
      many(",\"wheel_rates\":", k_wheels_);
      many(",\"wheel_torques\":", k_wheels_);
      if (v[at++] > 0.0)
        one(",\"attitude_error\":");
      else
        ++at;
    }
    out += '}';
    if (at != state_size()) throw std::logic_error("state_line: the layout of fields() moved");
    PyObject* bytes = PyBytes_FromStringAndSize(out.data(), static_cast<Py_ssize_t>(out.size()));
    if (bytes == nullptr) bp::throw_error_already_set();
    return bp::object(bp::handle<>(bytes));
  }

  // The fields of state(), in order, with their sizes: the one place the layout is written
  // down (write_state follows it, state_size sums it; Python slices the array by it).
  std::vector<std::pair<const char*, long>> fields() const {
    std::vector<std::pair<const char*, long>> out{
        {"seq", 1}, {"t", 1}, {"base_position", 3}, {"base_quaternion", 4}, {"base_twist", 6},
        {"q", n_}, {"dq", n_}, {"ee_position", 3}, {"ee_quaternion", 4}, {"ref_position", 3},
        {"ref_quaternion", 4}, {"err_pos", 1}, {"err_rot", 1}, {"momentum", 6}, {"com", 3},
        {"sigma_min", 1}, {"rate_limited", 1}, {"tau", n_}};
    if (k_wheels_ > 0)
      out.insert(out.end(), {{"wheels", k_wheels_}, {"wheel_rates", k_wheels_},
                             {"wheel_torques", k_wheels_}, {"attitude_control", 1},
                             {"attitude_error", 1}});
    return out;
  }
  bp::list state_layout() const {
    bp::list out;
    for (const auto& f : fields()) out.append(bp::make_tuple(f.first, f.second));
    return out;
  }
  long state_size() const {
    long size = 0;
    for (const auto& f : fields()) size += f.second;
    return size;
  }

  bp::dict stats() const {
    bp::dict d;
    d["max_err_pos"] = max_err_pos_;
    d["max_err_rot"] = max_err_rot_;
    d["min_sigma"] = min_sigma_;
    d["rate_limited_steps"] = rate_limited_steps_;
    d["max_momentum"] = max_momentum_;
    d["max_com_drift"] = max_com_drift_;
    d["tau_peak"] = VectorXd(tau_peak_);
    d["tau_peak_t"] = VectorXd(tau_peak_t_);
    d["q_min"] = VectorXd(q_min_);
    d["q_max"] = VectorXd(q_max_);
    d["tau_started"] = tau_started_;
    bp::dict snaps;
    for (const auto& kv : snapshots_) {
      Eigen::Matrix4d h = kv.second.base.toHomogeneousMatrix();
      snaps[kv.first] = bp::make_tuple(Eigen::MatrixXd(h), VectorXd(kv.second.probe),
                                       VectorXd(kv.second.joints));
    }
    d["snapshots"] = snaps;
    Eigen::Matrix4d last = last_base_.toHomogeneousMatrix();
    d["last_base"] = Eigen::MatrixXd(last);
    // A restabilize settled (AttitudeControl.settled, .index, .settle_time).
    d["settled"] = settled_;
    d["settle_index"] = settle_index_;
    d["settle_time"] = settle_time_;
    return d;
  }

  bp::dict failure() const {
    bp::dict d;
    d["code"] = static_cast<int>(failure_);
    d["t"] = fail_t_;
    d["joint"] = fail_j_;
    d["e_pos"] = fail_e_pos_;
    d["e_rot"] = fail_e_rot_;
    d["sigma"] = fail_sigma_;
    d["value"] = fail_value_;
    d["spin"] = fail_spin_;  // not-settled: the carrier's |ω| (value: its error to the goal)
    d["segment"] = fail_segment_;  // not-settled: the restabilize's index
    return d;
  }

  long steps() const { return steps_; }
  double t_reached() const { return t_reached_; }

 private:
  Target target(double t) {
    // CompiledPlan._local: the segment of the last call if it holds t, else the last one
    // starting at or before t; the local time clamped to the segment.
    int i = last_part_;
    const Segment* seg = &parts_[i];
    if (!(seg->t0 <= t && t < seg->t0 + seg->duration)) {
      const auto it = std::upper_bound(starts_.begin(), starts_.end(), t);
      i = std::max(0, static_cast<int>(it - starts_.begin()) - 1);
      last_part_ = i;
      seg = &parts_[i];
    }
    const double tl = std::min(std::max(t - seg->t0, 0.0), seg->duration);
    const double duration = seg->duration;
    Target out = std::visit([&](const auto& part) { return part.target(tl, duration); }, seg->part);
    if (out.fixed_rotation) out.fixed_rotation_of = i;
    return out;
  }

  // FreeFloating.terms: G, J* and the probe placement at θ (base frame), one forward pass.
  void terms(const VectorXd& theta) {
    q_.tail(nj_) = theta;
    const auto& a = pinocchio::computeCentroidalMap(model_, data_, q_);
    // (jac_ zeroed once: the frame's Jacobian writes the same columns, those of its joints'
    // support, every time.)
    pinocchio::getFrameJacobian(model_, data_, static_cast<pinocchio::FrameIndex>(cfg_.ee_frame_id), pinocchio::LOCAL_WORLD_ALIGNED, jac_);
    lu_.compute(a.leftCols<6>());
    if (!lu_.ok()) throw std::runtime_error("the base block of the centroidal map is singular");
    h_ = a.rightCols(nj_);
    lu_.solve_in_place(h_);  // h = A_b⁻¹ A_m = −G
    g_ = -h_;
    jstar_ = jac_.rightCols(nj_) - jac_.leftCols<6>() * h_;
    ee_ = pinocchio::updateFramePlacement(model_, data_, static_cast<pinocchio::FrameIndex>(cfg_.ee_frame_id));
    com_base_ = data_.com[0];
  }

  // FreeFloating.base_twist: v_b = G(θ) θ̇ without forming G.
  Vector6d base_twist(const VectorXd& theta, const VectorXd& rates) {
    q_twist_.tail(nj_) = theta;
    const auto& a = pinocchio::computeCentroidalMap(model_, twist_, q_twist_);
    lu_twist_.compute(a.leftCols<6>());
    if (!lu_twist_.ok()) throw std::runtime_error("the base block of the centroidal map is singular");
    rhs6_.noalias() = a.rightCols(nj_) * rates;
    lu_twist_.solve_in_place(rhs6_);
    return -rhs6_;
  }

  // The Jacobian the arm's tracking solves with: J*, or with wheels J*_m + J*_w B (the
  // oracle's `jarm`).
  const Matrix6x& jarm() const { return k_wheels_ > 0 ? jarm_ : jstar_; }

  // SquareSolver / dls_solve: the arm's θ̇ into rates_.head(n); σ_min, or NaN when the arm's
  // Jacobian is square and clearly regular (σ_min ≥ 1/‖J⁻¹‖_F ≥ the threshold: no damping,
  // not computed).
  double solve(const Vector6d& x) {
    const Matrix6x& jac = jarm();
    if (n_ == 6) {
      lu_j_.compute(jac);
      if (lu_j_.ok() && lu_j_.inverse_squared_norm() * cfg_.threshold * cfg_.threshold <= 1.0) {
        rhs6_ = x;
        lu_j_.solve_in_place(rhs6_);
        rates_.head(n_) = rhs6_;
        return std::numeric_limits<double>::quiet_NaN();
      }
    }
    svd_.compute(jac, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const VectorXd& s = svd_.singularValues();
    const double smin = s.size() == 6 ? s[5] : 0.0;
    const VectorXd ux = svd_.matrixU().transpose() * x;
    if (smin >= cfg_.threshold) {
      rates_.head(n_) = svd_.matrixV() * ux.cwiseQuotient(s);
    } else {
      const double r = smin / cfg_.threshold;
      const double lam2 = cfg_.damping * cfg_.damping * (1.0 - r * r);
      const VectorXd f = s.cwiseQuotient((s.array() * s.array() + lam2).matrix());
      rates_.head(n_) = svd_.matrixV() * f.cwiseProduct(ux);
    }
    return smin;
  }

  double sigma_min() {
    sv_.compute(jarm());
    const VectorXd& s = sv_.singularValues();
    return s.size() == 6 ? s[5] : 0.0;
  }

  // FreeFloatingDynamics.torques at the state, from the smooth motion through the states, and
  // the peaks and effort limit (Simulation._torques).
  void torques(double t) {
    const VectorXd smooth = 0.5 * (rates_ + prev_rates_);
    const VectorXd accel = (rates_ - prev_rates_) * cfg_.rate;
    const Vector6d vb = g_ * smooth;
    q_dyn_.tail(nj_) = theta_;
    VectorXd v(model_.nv);
    v << vb, smooth;
    pinocchio::crba(dyn_, dyn_data_, q_dyn_);
    MatrixXd& m = dyn_data_.M;
    m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
    const VectorXd& c = pinocchio::nonLinearEffects(dyn_, dyn_data_, q_dyn_, v);
    lu_m_.compute(m.topLeftCorner<6, 6>());
    if (!lu_ok(lu_m_)) throw std::runtime_error("the base block of the mass matrix is singular");
    const VectorXd vb_dot = lu_m_.solve(VectorXd(m.topRightCorner(6, nj_) * accel + c.head<6>()));
    tau_ = m.bottomRightCorner(nj_, nj_) * accel - m.bottomLeftCorner(nj_, 6) * vb_dot + c.tail(nj_);
    const VectorXd mag = tau_.head(n_).cwiseAbs();
    tau_started_ = true;
    for (long j = 0; j < n_; ++j) {
      if (mag[j] > tau_peak_[j]) tau_peak_t_[j] = t;
      tau_peak_[j] = std::max(tau_peak_[j], mag[j]);
    }
    bool over = false;
    for (long j = 0; j < n_; ++j) over = over || mag[j] > cfg_.effort_limit[j];
    if (over && failure_ == none) {
      Eigen::Index j;
      mag.cwiseQuotient(cfg_.effort_limit).maxCoeff(&j);
      fail(torque_limit, t, static_cast<int>(j));
      fail_value_ = tau_[j];
    }
    if (k_wheels_ > 0) {  // the wheels' torques against their limits
      Eigen::Index j;
      const double worst =
          tau_.tail(k_wheels_).cwiseAbs().cwiseQuotient(cfg_.wheel_effort_limit).maxCoeff(&j);
      if (worst > 1.0 && failure_ == none) {
        fail(wheel_torque_limit, t, static_cast<int>(j));
        fail_value_ = tau_[n_ + j];
      }
    }
  }

  void write_state() {
    const Step& c = ctx_;
    // Simulation._state: the momentum check, the CoM, the joint ranges.
    q_mom_ = q_;
    q_mom_.head<3>() = x_.translation();
    Eigen::Quaterniond quat(x_.rotation());
    q_mom_.segment<4>(3) = quat.coeffs();
    VectorXd v(model_.nv);
    v << c.v0, rates_;
    const Vector6d h = pinocchio::computeCentroidalMomentum(model_, mom_, q_mom_, v).toVector();
    const Vector3d com = x_.act(com_base_);
    max_momentum_ = std::max(max_momentum_, h.cwiseAbs().maxCoeff());
    const Vector3d d = com - com0_;
    max_com_drift_ = std::max(max_com_drift_, std::sqrt(d.dot(d)));
    q_min_ = q_min_.cwiseMin(theta_.head(n_));
    q_max_ = q_max_.cwiseMax(theta_.head(n_));
    state_base_ = x_;
    double* o = state_.data();
    *o++ = static_cast<double>(k_);
    *o++ = c.t;
    for (int j = 0; j < 3; ++j) *o++ = x_.translation()[j];
    matrix_to_quaternion(x_.rotation(), o);
    o += 4;
    for (int j = 0; j < 6; ++j) *o++ = c.v0[j];
    for (long j = 0; j < n_; ++j) *o++ = theta_[j];
    for (long j = 0; j < n_; ++j) *o++ = rates_[j];
    for (int j = 0; j < 3; ++j) *o++ = c.p_e[j];
    matrix_to_quaternion(c.r_e, o);
    o += 4;
    for (int j = 0; j < 3; ++j) *o++ = c.p_show[j];
    matrix_to_quaternion(c.r_show, o);
    o += 4;
    *o++ = c.e_pos;
    *o++ = c.e_rot;
    for (int j = 0; j < 6; ++j) *o++ = h[j];
    for (int j = 0; j < 3; ++j) *o++ = com[j];
    *o++ = c.sigma;
    *o++ = c.limited ? 1.0 : 0.0;
    for (long j = 0; j < n_; ++j) *o++ = tau_[j];
    if (k_wheels_ > 0) {
      for (long j = n_; j < nj_; ++j) *o++ = theta_[j];
      for (long j = n_; j < nj_; ++j) *o++ = rates_[j];
      for (long j = n_; j < nj_; ++j) *o++ = tau_[j];
      *o++ = law_ ? 1.0 : 0.0;
      *o++ = law_ ? att_error_ : 0.0;
    }
  }

  // What one control step decides at its start (the oracle's locals of one iteration).
  struct Step {
    double t = 0, e_pos = 0, e_rot = 0, sigma = 0;
    bool last = false, failing = false, limited = false;
    Vector6d v0;
    Vector3d p_e, p_show;
    Matrix3d r_e, r_show;
    Target next;
  };

  // The control step k_ up to its state: the command, the checks.
  void begin_step() {
    Step& c = ctx_;
    const long k = k_;
    c.t = static_cast<double>(k) / cfg_.rate;
    if (next_start_ < cfg_.start_steps.size() && cfg_.start_steps[next_start_].first == k) {
      // The segment starts from the joints the arm has now (the oracle's begin, then target).
      std::visit(
          [&](auto& part) {
            if constexpr (TakesJoints<std::decay_t<decltype(part)>>::value)
              part.begin(VectorXd(theta_.head(n_)));
          },
          parts_[cfg_.start_steps[next_start_].second].part);
      ++next_start_;
      ref_ = target(c.t);
    }
    if (k_wheels_ > 0) attitude_at(c.t);  // the wheels' law: B, c and the arm's Jacobian
    c.last = k == cfg_.steps_total;
    c.next = c.last ? ref_ : target(static_cast<double>(k + 1) / cfg_.rate);
    const Matrix3d rb = x_.rotation();
    xe_ = x_ * ee_;
    c.p_e = xe_.translation();
    c.r_e = xe_.rotation();
    c.sigma = std::numeric_limits<double>::quiet_NaN();  // NaN: not computed (the oracle's None)
    if (ref_.joint) {
      if (c.next.joint && !c.next.none)
        rates_.head(n_) = (c.next.q - ref_.q) * cfg_.rate + cfg_.kp * (ref_.q - theta_.head(n_));
      else
        rates_.head(n_) = cfg_.kp * (ref_.q - theta_.head(n_));
      if (k_wheels_ > 0) rates_.tail(k_wheels_) = wc_ + wb_ * rates_.head(n_);
      c.sigma = sigma_min();
      c.p_show = c.p_e;
      c.r_show = c.r_e;
      c.e_pos = c.e_rot = 0.0;
    } else {
      const Vector3d e_lin = ref_.p - c.p_e;
      const Vector3d e_ang = pinocchio::log3(Matrix3d(ref_.r * c.r_e.transpose()));
      Vector3d v_ff = Vector3d::Zero(), w_ff = Vector3d::Zero();
      bool w_zero = true;
      if (!c.next.joint) {
        v_ff = (c.next.p - ref_.p) * cfg_.rate;
        const bool same = c.last || (ref_.fixed_rotation_of >= 0 &&
                                     c.next.fixed_rotation_of == ref_.fixed_rotation_of);
        if (!same) {
          w_ff = pinocchio::log3(Matrix3d(c.next.r * ref_.r.transpose())) * cfg_.rate;
          w_zero = false;
        }
      }
      const Vector3d w_cmd = w_zero ? Vector3d(cfg_.ko * e_ang) : Vector3d(w_ff + cfg_.ko * e_ang);
      Vector6d cmd;
      cmd.head<3>() = rb.transpose() * Vector3d(v_ff + cfg_.kp * e_lin);
      cmd.tail<3>() = rb.transpose() * w_cmd;
      if (k_wheels_ > 0) {  // the wheels' part of the probe's twist is given: the arm's the rest
        cmd -= jstar_.rightCols(k_wheels_) * wc_;
        c.sigma = solve(cmd);
        rates_.tail(k_wheels_) = wc_ + wb_ * rates_.head(n_);
      } else {
        c.sigma = solve(cmd);
      }
      c.e_pos = std::sqrt(e_lin[0] * e_lin[0] + e_lin[1] * e_lin[1] + e_lin[2] * e_lin[2]);
      c.e_rot = std::sqrt(e_ang[0] * e_ang[0] + e_ang[1] * e_ang[1] + e_ang[2] * e_ang[2]);
      c.p_show = ref_.p;
      c.r_show = ref_.r;
      if (c.e_pos > max_err_pos_) max_err_pos_ = c.e_pos;
      if (c.e_rot > max_err_rot_) max_err_rot_ = c.e_rot;
    }
    c.limited = (rates_.head(n_).cwiseAbs().cwiseProduct(inv_limit_)).maxCoeff() > 1.0;
    if (!std::isnan(c.sigma) && c.sigma < min_sigma_) min_sigma_ = c.sigma;
    for (long s : cfg_.snapshot_steps)
      if (s == k) snapshots_[k] = Snapshot{x_, Vector3d(c.p_e), VectorXd(theta_.head(n_))};
    c.v0 = g_ * rates_;
    c.failing = false;
    if (!(c.e_pos <= cfg_.bound_pos && c.e_rot <= cfg_.bound_rot)) {
      c.failing = true;
      if (std::isnan(c.e_pos) || std::isnan(c.e_rot))
        fail(internal, c.t, -1);
      else
        fail(!std::isnan(c.sigma) && c.sigma < cfg_.threshold ? singular : tracking, c.t, -1);
      fail_e_pos_ = c.e_pos;
      fail_e_rot_ = c.e_rot;
      fail_sigma_ = c.sigma;
    }
    if (c.limited) {
      rate_limited_steps_ += 1;
      if (!c.failing) {  // the motors cannot: the mission as planned is not flyable
        Eigen::Index j;
        (rates_.head(n_).cwiseAbs().cwiseQuotient(cfg_.rate_limit)).maxCoeff(&j);
        fail(rate_limit, c.t, static_cast<int>(j));
        c.failing = true;
      }
    }
    if (k_wheels_ > 0 && !c.failing) c.failing = attitude_check();
  }

  // ---- the attitude control: services/kinematics/attitude.py AttitudeControl ---------------

  // CompiledPlan.segment_index: the last segment starting at or before t.
  int segment_index(double t) const {
    const auto it = std::upper_bound(starts_.begin(), starts_.end(), t);
    return std::max(0, static_cast<int>(it - starts_.begin()) - 1);
  }

  // AttitudeControl.at: the segment's law (begun at its first step), then Wheels.arm_problem:
  // θ̇_w = B θ̇_m + c (wb_, wc_) and J*_m + J*_w B (jarm_), at the control step at t.
  void attitude_at(double t) {
    const int i = segment_index(t);
    if (i != att_index_) attitude_begin(i, t);
    const long n = n_, kw = k_wheels_;
    if (!law_) {  // off: the wheels keep their rates (B = 0: J*_m + J*_w B is J*_m)
      wb_.setZero();
      wc_ = held_;
      jarm_ = jstar_.leftCols(n);
      return;
    } else {  // AttitudeLaw.command at the segment's local time
      const double tl = t - att_t0_;
      const Matrix3d& rotation = x_.rotation();
      const Matrix3d r_ref = slew_.at(tl);
      const Matrix3d r_next = slew_.at(tl + dt_);
      const Vector3d w_ff = pinocchio::log3(Matrix3d(r_ref.transpose() * r_next)) / dt_;
      const Vector3d e = pinocchio::log3(Matrix3d(rotation.transpose() * r_ref));
      const Vector3d w_cmd = w_ff + cfg_.gain_attitude * e;
      att_error_ = e.norm();
      const MatrixXd p = pinv(g_.bottomRows<3>().rightCols(kw));  // P = G_ωw⁺
      wb_ = -p * g_.bottomRows<3>().leftCols(n);
      wc_ = p * w_cmd;
    }
    jarm_ = jstar_.leftCols(n) + jstar_.rightCols(kw) * wb_;
  }

  // AttitudeControl._begin: segment i begins at this control step, the carrier at x_.
  void attitude_begin(int i, double t) {
    const Segment& seg = parts_[i];
    att_index_ = i;
    att_t0_ = seg.t0;
    held_ = prev_rates_.tail(k_wheels_);
    starts_out_.push_back(SegmentStart{i, t, x_});
    if (seg.attitude.mode == AttitudeSpec::Mode::off) {
      law_ = false;
      return;
    }
    const Matrix3d rotation = x_.rotation();
    slew_ = Slew{};
    slew_.r0 = rotation;
    if (seg.attitude.mode == AttitudeSpec::Mode::slew) {
      const Matrix3d& goal = seg.attitude.goal;
      const Vector3d w = pinocchio::log3(Matrix3d(rotation.transpose() * goal));
      const double angle = w.norm();
      const Vector3d axis = angle > 0 ? Vector3d(w / angle) : Vector3d::UnitX();
      double rate = 0.0, accel = 0.0;
      slew_limits(axis, rate, accel);
      if (const auto* r = std::get_if<RestabilizePart>(&seg.part)) {  // the limits it gives
        if (!std::isnan(r->max_rate) && r->max_rate != 0.0) rate = r->max_rate;
        if (!std::isnan(r->max_accel) && r->max_accel != 0.0) accel = r->max_accel;
      }
      slew_ = Slew::between(rotation, goal, rate, accel);
    }
    slew_goal_ = slew_.goal();
    law_ = true;
  }

  // attitude.slew_limits: (ω_max, α_max) of a slew about `axis` with the arm at rest at θ.
  void slew_limits(const Vector3d& axis, double& rate, double& accel) {
    const long n = n_, kw = k_wheels_;
    const MatrixXd p = pinv(g_.bottomRows<3>().rightCols(kw));
    const VectorXd speed = p * axis;
    q_dyn_.tail(nj_) = theta_;
    pinocchio::crba(dyn_, dyn_data_, q_dyn_);
    MatrixXd& m = dyn_data_.M;
    m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
    const VectorXd torque =
        (m.block(6 + n, 0, kw, 6) * g_.rightCols(kw) + m.block(6 + n, 6 + n, kw, kw)) * speed;
    double r = std::numeric_limits<double>::infinity(), a = r;
    for (long j = 0; j < kw; ++j) {
      r = std::min(r, cfg_.wheel_rate_limit[j] / std::abs(speed[j]));
      a = std::min(a, cfg_.wheel_effort_limit[j] / std::abs(torque[j]));
    }
    rate = cfg_.wheel_margin * r;
    accel = cfg_.wheel_margin * a;
  }

  // AttitudeControl.check: a wheel over its top speed fails the step; a restabilize settles
  // (the mission ends at this step's state) or, at the mission's last step, fails not-settled.
  bool attitude_check() {
    const Step& c = ctx_;
    Eigen::Index j;
    const double worst =
        rates_.tail(k_wheels_).cwiseAbs().cwiseQuotient(cfg_.wheel_rate_limit).maxCoeff(&j);
    if (worst > 1.0) {
      if (fail(wheel_saturated, c.t, static_cast<int>(j))) fail_value_ = rates_[n_ + j];
      return true;
    }
    const Segment& seg = parts_[att_index_];
    const auto* r = std::get_if<RestabilizePart>(&seg.part);
    if (r == nullptr || !law_) return false;
    const double error = pinocchio::log3(Matrix3d(slew_goal_.transpose() * x_.rotation())).norm();
    const double spin = c.v0.tail<3>().norm();
    if (error <= r->tolerance && spin <= r->rate_tolerance) {
      settled_ = true;
      settle_index_ = att_index_;
      settle_time_ = c.t - seg.t0;
      return false;
    }
    if (c.last) {
      if (fail(not_settled, c.t, -1)) {
        fail_value_ = error;
        fail_spin_ = spin;
        fail_segment_ = att_index_;
      }
      return true;
    }
    return false;
  }

  // The rest of control step k_: the joint-limit look, the base's Magnus step.
  void finish_step() {
    Step& c = ctx_;
    VectorXd& theta_next = theta_next_;
    theta_next = theta_ + dt_ * rates_;
    if (check_in_ > 0) {
      check_in_ -= 1;
    } else {
      const auto arm = theta_next.head(n_);
      const double margin =
          (arm - cfg_.lower).cwiseMin(cfg_.upper - arm).cwiseQuotient(max_step_).minCoeff();
      if (margin < 0.0) {
        long j = 0;
        for (; j < n_; ++j)
          if (theta_next[j] < cfg_.lower[j] || theta_next[j] > cfg_.upper[j]) break;
        if (j == n_) j = 0;
        fail(joint_limit, c.t, static_cast<int>(j));
        fail_value_ = theta_next[j];
        if (std::isnan(c.sigma)) c.sigma = sigma_min();
        torques(c.t);
        write_state();
        t_reached_ = c.t;
        done_ = true;
        return;
      }
      // No joint can reach a limit sooner than `margin` steps at its rate limit (a faster
      // joint ends the mission), so the next look can wait that long, exactly.
      check_in_ = std::min(static_cast<long>(margin) - 1, 100L);
    }
    theta_mid_ = 0.5 * (theta_ + theta_next);
    const Vector6d vm = base_twist(theta_mid_, rates_);
    terms(theta_next);
    const Vector6d v1 = g_ * rates_;
    x_ = x_ * pinocchio::exp6(pinocchio::Motion(magnus4(c.v0, vm, v1, dt_)));
    theta_ = theta_next;
    prev_rates_ = rates_;
    ref_ = c.next;
    steps_ = k_ + 1;
    last_base_ = x_;
    ++k_;
  }

  // The first failure is the mission's: whether this one is.
  bool fail(Failure f, double t, int j) {
    if (failure_ != none) return false;
    failure_ = f;
    fail_t_ = t;
    fail_j_ = j;
    return true;
  }

  const LoopConfig cfg_;  // first: read before anything else is built
  pinocchio::Model model_, dyn_;
  pinocchio::Data data_, twist_, mom_, dyn_data_;
  long n_ = 0, k_wheels_ = 0, nj_ = 0;  // the arm's joints, the wheels, all of them
  // From the configuration, once.
  double dt_ = 0;
  VectorXd inv_limit_, max_step_;
  std::vector<Segment> parts_;  // the configuration's, which a part's begin() completes
  std::vector<double> starts_;  // each part's t0, to find the part of a time
  int last_part_ = 0;
  std::size_t next_start_ = 0;  // the next of cfg_.start_steps

  // The loop's state.
  long k_ = 0, steps_ = 0, check_in_ = 0;
  bool done_ = false, pending_ = false;
  Step ctx_;
  double t_reached_ = 0.0;
  SE3 x_, ee_, xe_, last_base_ = SE3::Identity();
  VectorXd theta_, rates_, prev_rates_, tau_, q_, q_twist_, q_dyn_, q_mom_;
  Matrix6x g_, jstar_, h_;  // over all n + K joints
  MatrixXd jac_;
  // A step's work arrays, kept (no allocation per step): θ at the step's end and middle, the
  // 6-vectors the LUs solve for (dynamic, so that they are solved as they always were).
  VectorXd theta_next_, theta_mid_, rhs6_;
  SE3 state_base_ = SE3::Identity();  // x_ at the state last written

  // The attitude control (a robot with wheels): the segment whose law runs, its start, the
  // law (none: off, the wheels keep `held_`), the arm's problem of the step.
  int att_index_ = -1;
  double att_t0_ = 0.0;
  bool law_ = false;
  Slew slew_;
  Matrix3d slew_goal_ = Matrix3d::Identity();
  double att_error_ = 0.0;
  VectorXd held_, wc_;
  MatrixXd wb_;
  Matrix6x jarm_;
  bool settled_ = false;
  int settle_index_ = -1;
  double settle_time_ = 0.0;
  struct SegmentStart {
    int segment;
    double t;
    SE3 base;
  };
  std::vector<SegmentStart> starts_out_;  // those of the last advance()
  Vector3d com_base_, com0_;
  Target ref_;
  Lu6 lu_, lu_twist_, lu_j_;
  Eigen::PartialPivLU<MatrixXd> lu_m_;
  Eigen::JacobiSVD<MatrixXd> svd_, sv_;
  VectorXd state_;

  // Statistics (Simulation._Stats).
  double max_err_pos_ = 0, max_err_rot_ = 0, min_sigma_ = std::numeric_limits<double>::infinity();
  long rate_limited_steps_ = 0;
  double max_momentum_ = 0, max_com_drift_ = 0;
  VectorXd tau_peak_, tau_peak_t_, q_min_, q_max_;
  bool tau_started_ = false;
  struct Snapshot {
    SE3 base;
    Vector3d probe;
    VectorXd joints;
  };
  std::map<long, Snapshot> snapshots_;

  Failure failure_ = none;
  double fail_t_ = 0, fail_e_pos_ = 0, fail_e_rot_ = 0, fail_value_ = 0;
  double fail_sigma_ = std::numeric_limits<double>::quiet_NaN();
  double fail_spin_ = 0.0;
  int fail_j_ = -1, fail_segment_ = -1;
};

}  // namespace

void export_collision();  // native/collision.cpp
void export_text();  // native/text.cpp
void export_frames();  // native/frames.cpp
void export_stream_rows();  // native/stream_rows.cpp
void export_clearance_line();  // native/clearance_line.cpp
void export_mcap_chunk();  // native/mcap_chunk.cpp

BOOST_PYTHON_MODULE(_native) {
  eigenpy::enableEigenPy();
  export_collision();
  export_text();
  export_frames();
  export_stream_rows();
  export_clearance_line();
  export_mcap_chunk();
  bp::class_<MissionLoop, boost::noncopyable>(
      "MissionLoop", "The kinematics core's mission loop (services.kinematics.native).",
      bp::init<const pinocchio::Model&, const bp::dict&>(bp::args("self", "model", "config")))
      .def("advance", &MissionLoop::advance)
      .def("state", &MissionLoop::state)
      .def("seq_t", &MissionLoop::seq_t)
      .def("state_line", &MissionLoop::state_line)
      .def("base", &MissionLoop::base)
      .def("segment_starts", &MissionLoop::segment_starts)
      .def("stats", &MissionLoop::stats)
      .def("failure", &MissionLoop::failure)
      .add_property("steps", &MissionLoop::steps)
      .add_property("t_reached", &MissionLoop::t_reached)
      .def("state_layout", &MissionLoop::state_layout);
}
