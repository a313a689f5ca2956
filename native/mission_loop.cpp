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

#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "floats.hpp"
#include "nogil.hpp"

namespace bp = boost::python;
using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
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

// ---- the plan as functions of time: services/planner/reference.py --------------------------

enum class Kind { line, circle, hold, joints };

struct Part {
  Kind kind;
  double t0 = 0.0, duration = 0.0;
  // line: p0, r0, dp, w, turns; circle: c, e1, e2, rot, angle profile; hold: p, r or q;
  // joints: waypoints (rows), step.
  Vector3d p0, dp, w, c, e1, e2;
  Matrix3d r0;
  bool turns = false, trapezoid = false, has_q = false;
  double angle = 0.0, blend = 0.0, sign = 1.0, step = 0.0;
  VectorXd q;
  MatrixXd waypoints;
};

struct Target {
  bool joint = false;  // a joint-space target: q is set, p and r are not
  Vector3d p;
  Matrix3d r;
  VectorXd q;
  // The oracle's `r_next is r_ref`: the same part returning its one fixed rotation object.
  int fixed_rotation_of = -1;
};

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

template <typename T>
T get(const bp::dict& d, const char* key) {
  bp::extract<T> x(d[key]);
  if (!x.check()) throw std::invalid_argument(std::string("mission loop: bad value for ") + key);
  return x();
}

// A 3×3 from any nested sequence (a numpy array or lists), row by row.
Matrix3d matrix3(const bp::object& o) {
  Matrix3d r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = bp::extract<double>(o[i][j]);
  return r;
}

Vector3d vector3(const bp::object& o) {
  return Vector3d(bp::extract<double>(o[0]), bp::extract<double>(o[1]), bp::extract<double>(o[2]));
}

VectorXd vectorx(const bp::object& o) {
  const long n = bp::len(o);
  VectorXd v(n);
  for (long i = 0; i < n; ++i) v[i] = bp::extract<double>(o[i]);
  return v;
}

bool lu_ok(const Eigen::PartialPivLU<MatrixXd>& lu) {
  const auto d = lu.matrixLU().diagonal();
  for (Eigen::Index i = 0; i < d.size(); ++i)
    if (d[i] == 0.0) return false;
  return true;
}

// Failure codes, the reasons' order of services/kinematics/simulation.py's checks.
enum Failure { none = 0, internal = 1, tracking = 2, singular = 3, rate_limit = 4,
               joint_limit = 5, torque_limit = 6 };

class MissionLoop {
 public:
  MissionLoop(const pinocchio::Model& model, const bp::dict& cfg)
      : model_(model), dyn_(model), data_(model), twist_(model), mom_(model), dyn_data_(model) {
    dyn_.gravity.setZero();  // in free fall: no gravity to hold
    dyn_data_ = pinocchio::Data(dyn_);
    n_ = model_.nv - 6;
    if (model_.nq != 7 + n_) throw std::invalid_argument("mission loop: the arm's joints must be 1-DOF");
    fid_ = get<int>(cfg, "ee_frame_id");
    rate_ = get<double>(cfg, "rate");
    dt_ = 1.0 / rate_;  // the oracle's dt, the same float
    kp_ = get<double>(cfg, "kp");
    ko_ = get<double>(cfg, "ko");
    damping_ = get<double>(cfg, "damping");
    threshold_ = get<double>(cfg, "threshold");
    bound_pos_ = get<double>(cfg, "bound_pos");
    bound_rot_ = get<double>(cfg, "bound_rot");
    steps_total_ = get<long>(cfg, "steps_total");
    decimation_ = get<long>(cfg, "decimation");
    lower_ = vectorx(cfg["lower"]);
    upper_ = vectorx(cfg["upper"]);
    rate_limit_ = vectorx(cfg["rate_limit"]);
    effort_limit_ = vectorx(cfg["effort_limit"]);
    theta_ = vectorx(cfg["joints0"]);
    if (theta_.size() != n_ || lower_.size() != n_ || upper_.size() != n_ ||
        rate_limit_.size() != n_ || effort_limit_.size() != n_)
      throw std::invalid_argument("mission loop: joint arrays do not match the model");
    x_ = SE3(matrix3(cfg["base0_rotation"]), vector3(cfg["base0_translation"]));
    last_base_ = x_;
    const bp::list circle = bp::extract<bp::list>(cfg["circle_steps"]);
    for (long i = 0; i < bp::len(circle); ++i) circle_steps_.push_back(bp::extract<long>(circle[i]));
    const bp::list parts = bp::extract<bp::list>(cfg["parts"]);
    for (long i = 0; i < bp::len(parts); ++i) parts_.push_back(part(bp::extract<bp::dict>(parts[i])));
    if (parts_.empty()) throw std::invalid_argument("mission loop: a plan without segments");
    for (const Part& p : parts_) starts_.push_back(p.t0);

    inv_limit_ = rate_limit_.cwiseInverse();
    max_step_ = dt_ * rate_limit_;
    q_ = pinocchio::neutral(model_);
    q_twist_ = q_;
    q_dyn_ = pinocchio::neutral(dyn_);
    jac_ = MatrixXd::Zero(6, model_.nv);
    prev_rates_ = VectorXd::Zero(n_);
    rates_ = VectorXd::Zero(n_);
    state_ = VectorXd::Zero(state_size());

    terms(theta_);  // G, J*, the probe placement at θ0
    com0_ = x_.act(Vector3d(data_.com[0]));
    q_min_ = theta_;
    q_max_ = theta_;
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
    if (done_) return -1;
    if (pending_) {
      pending_ = false;
      finish_step();
      if (done_) return 1;
    }
    while (k_ <= steps_total_) {
      begin_step();
      Step& c = ctx_;
      if (k_ % decimation_ == 0 || c.last || c.failing) {
        if (std::isnan(c.sigma)) {
          c.sigma = sigma_min();
          min_sigma_ = std::min(min_sigma_, c.sigma);
        }
        torques(c.t);
        c.failing = c.failing || failure_ != none;
        write_state();
        t_reached_ = c.t;
        if (c.last || c.failing) {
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
  // CoM (3), σ_min, rate_limited, τ (n)].
  VectorXd state() const { return state_; }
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
    out += '}';
    if (at != state_size()) throw std::logic_error("state_line: the layout of fields() moved");
    PyObject* bytes = PyBytes_FromStringAndSize(out.data(), static_cast<Py_ssize_t>(out.size()));
    if (bytes == nullptr) bp::throw_error_already_set();
    return bp::object(bp::handle<>(bytes));
  }

  // The fields of state(), in order, with their sizes: the one place the layout is written
  // down (write_state follows it, state_size sums it; Python slices the array by it).
  std::vector<std::pair<const char*, long>> fields() const {
    return {{"seq", 1}, {"t", 1}, {"base_position", 3}, {"base_quaternion", 4}, {"base_twist", 6},
            {"q", n_}, {"dq", n_}, {"ee_position", 3}, {"ee_quaternion", 4}, {"ref_position", 3},
            {"ref_quaternion", 4}, {"err_pos", 1}, {"err_rot", 1}, {"momentum", 6}, {"com", 3},
            {"sigma_min", 1}, {"rate_limited", 1}, {"tau", n_}};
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
      Eigen::Matrix4d h = kv.second.first.toHomogeneousMatrix();
      snaps[kv.first] = bp::make_tuple(Eigen::MatrixXd(h), VectorXd(kv.second.second));
    }
    d["snapshots"] = snaps;
    Eigen::Matrix4d last = last_base_.toHomogeneousMatrix();
    d["last_base"] = Eigen::MatrixXd(last);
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
    return d;
  }

  long steps() const { return steps_; }
  double t_reached() const { return t_reached_; }

 private:
  Part part(const bp::dict& d) const {
    Part p;
    const std::string kind = get<std::string>(d, "kind");
    p.t0 = get<double>(d, "t0");
    p.duration = get<double>(d, "duration");
    if (kind == "line") {
      p.kind = Kind::line;
      p.p0 = vector3(d["p0"]);
      p.r0 = matrix3(d["r0"]);
      p.dp = vector3(d["dp"]);
      p.w = vector3(d["w"]);
      p.turns = get<bool>(d, "turns");
    } else if (kind == "circle") {
      p.kind = Kind::circle;
      p.c = vector3(d["c"]);
      p.e1 = vector3(d["e1"]);
      p.e2 = vector3(d["e2"]);
      p.r0 = matrix3(d["rot"]);
      const std::string profile = get<std::string>(d, "profile");
      if (profile != "quintic" && profile != "trapezoid")
        throw std::invalid_argument("mission loop: unknown profile " + profile);
      p.trapezoid = profile == "trapezoid";
      p.angle = get<double>(d, "angle");
      p.blend = get<double>(d, "blend");
      p.sign = get<double>(d, "sign");
    } else if (kind == "hold") {
      p.kind = Kind::hold;
      p.p0 = vector3(d["p"]);
      p.r0 = matrix3(d["r"]);
      p.has_q = d.has_key("q") && !bp::object(d["q"]).is_none();
      if (p.has_q) p.q = vectorx(d["q"]);
    } else if (kind == "joints") {
      p.kind = Kind::joints;
      const bp::object w = d["waypoints"];
      const long rows = bp::len(w);
      if (rows < 2) throw std::invalid_argument("mission loop: a joint path of fewer than 2 points");
      p.waypoints.resize(rows, n_);
      for (long i = 0; i < rows; ++i) p.waypoints.row(i) = vectorx(w[i]).transpose();
      p.step = get<double>(d, "step");
    } else {
      throw std::invalid_argument("mission loop: unknown segment kind " + kind);
    }
    return p;
  }

  Target target(double t) {
    // CompiledPlan._local: the segment of the last call if it holds t, else the last one
    // starting at or before t; the local time clamped to the segment.
    int i = last_part_;
    const Part* seg = &parts_[i];
    if (!(seg->t0 <= t && t < seg->t0 + seg->duration)) {
      const auto it = std::upper_bound(starts_.begin(), starts_.end(), t);
      i = std::max(0, static_cast<int>(it - starts_.begin()) - 1);
      last_part_ = i;
      seg = &parts_[i];
    }
    const double tl = std::min(std::max(t - seg->t0, 0.0), seg->duration);
    Target out;
    switch (seg->kind) {
      case Kind::line: {
        const double s = quintic_in_time(tl, seg->duration).s;
        if (seg->turns) {
          out.r = seg->r0 * pinocchio::exp3(Vector3d(s * seg->w));
        } else {
          out.r = seg->r0;
          out.fixed_rotation_of = i;
        }
        out.p = seg->p0 + s * seg->dp;
        break;
      }
      case Kind::circle: {
        const Profile3 a = seg->trapezoid ? trapezoid_angle(tl, seg->duration, seg->angle, seg->blend)
                                          : quintic_in_time(tl, seg->duration, seg->angle);
        const double th = seg->sign * a.s;
        const double co = std::cos(th), si = std::sin(th);
        for (int j = 0; j < 3; ++j) out.p[j] = seg->c[j] + co * seg->e1[j] + si * seg->e2[j];
        out.r = seg->r0;
        out.fixed_rotation_of = i;
        break;
      }
      case Kind::hold:
        if (seg->has_q) {
          out.joint = true;
          out.q = seg->q;
        } else {
          out.p = seg->p0;
          out.r = seg->r0;
          out.fixed_rotation_of = i;
        }
        break;
      case Kind::joints: {
        const long rows = seg->waypoints.rows();
        const long k = std::min(static_cast<long>(py_floordiv(tl, seg->step)), rows - 2);
        const double s = quintic_in_time(tl - static_cast<double>(k) * seg->step, seg->step).s;
        out.joint = true;
        out.q = seg->waypoints.row(k).transpose() +
                s * (seg->waypoints.row(k + 1) - seg->waypoints.row(k)).transpose();
        break;
      }
    }
    return out;
  }

  // FreeFloating.terms: G, J* and the probe placement at θ (base frame), one forward pass.
  void terms(const VectorXd& theta) {
    q_.tail(n_) = theta;
    const auto& a = pinocchio::computeCentroidalMap(model_, data_, q_);
    jac_.setZero();
    pinocchio::getFrameJacobian(model_, data_, static_cast<pinocchio::FrameIndex>(fid_), pinocchio::LOCAL_WORLD_ALIGNED, jac_);
    lu_.compute(a.leftCols<6>());
    if (!lu_ok(lu_)) throw std::runtime_error("the base block of the centroidal map is singular");
    const MatrixXd h = lu_.solve(a.rightCols(n_));  // h = A_b⁻¹ A_m = −G
    g_ = -h;
    jstar_ = jac_.rightCols(n_) - jac_.leftCols<6>() * h;
    ee_ = pinocchio::updateFramePlacement(model_, data_, static_cast<pinocchio::FrameIndex>(fid_));
    com_base_ = data_.com[0];
  }

  // FreeFloating.base_twist: v_b = G(θ) θ̇ without forming G.
  Vector6d base_twist(const VectorXd& theta, const VectorXd& rates) {
    q_twist_.tail(n_) = theta;
    const auto& a = pinocchio::computeCentroidalMap(model_, twist_, q_twist_);
    lu_twist_.compute(a.leftCols<6>());
    if (!lu_ok(lu_twist_)) throw std::runtime_error("the base block of the centroidal map is singular");
    return -lu_twist_.solve(VectorXd(a.rightCols(n_) * rates));
  }

  // SquareSolver / dls_solve: θ̇ into rates_; σ_min, or NaN when J* is square and clearly
  // regular (σ_min ≥ 1/‖J*⁻¹‖_F ≥ the threshold: no damping, not computed).
  double solve(const Vector6d& x) {
    if (n_ == 6) {
      lu_j_.compute(jstar_);
      if (lu_ok(lu_j_)) {
        const MatrixXd inv = lu_j_.inverse();
        if (inv.squaredNorm() * threshold_ * threshold_ <= 1.0) {
          rates_ = lu_j_.solve(VectorXd(x));
          return std::numeric_limits<double>::quiet_NaN();
        }
      }
    }
    svd_.compute(jstar_, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const VectorXd& s = svd_.singularValues();
    const double smin = s.size() == 6 ? s[5] : 0.0;
    const VectorXd ux = svd_.matrixU().transpose() * x;
    if (smin >= threshold_) {
      rates_ = svd_.matrixV() * ux.cwiseQuotient(s);
    } else {
      const double r = smin / threshold_;
      const double lam2 = damping_ * damping_ * (1.0 - r * r);
      const VectorXd f = s.cwiseQuotient((s.array() * s.array() + lam2).matrix());
      rates_ = svd_.matrixV() * f.cwiseProduct(ux);
    }
    return smin;
  }

  double sigma_min() {
    sv_.compute(jstar_);
    const VectorXd& s = sv_.singularValues();
    return s.size() == 6 ? s[5] : 0.0;
  }

  // FreeFloatingDynamics.torques at the state, from the smooth motion through the states, and
  // the peaks and effort limit (Simulation._torques).
  void torques(double t) {
    const VectorXd smooth = 0.5 * (rates_ + prev_rates_);
    const VectorXd accel = (rates_ - prev_rates_) * rate_;
    const Vector6d vb = g_ * smooth;
    q_dyn_.tail(n_) = theta_;
    VectorXd v(model_.nv);
    v << vb, smooth;
    pinocchio::crba(dyn_, dyn_data_, q_dyn_);
    MatrixXd& m = dyn_data_.M;
    m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
    const VectorXd& c = pinocchio::nonLinearEffects(dyn_, dyn_data_, q_dyn_, v);
    lu_m_.compute(m.topLeftCorner<6, 6>());
    if (!lu_ok(lu_m_)) throw std::runtime_error("the base block of the mass matrix is singular");
    const VectorXd vb_dot = lu_m_.solve(VectorXd(m.topRightCorner(6, n_) * accel + c.head<6>()));
    tau_ = m.bottomRightCorner(n_, n_) * accel - m.bottomLeftCorner(n_, 6) * vb_dot + c.tail(n_);
    const VectorXd mag = tau_.cwiseAbs();
    tau_started_ = true;
    for (long j = 0; j < n_; ++j) {
      if (mag[j] > tau_peak_[j]) tau_peak_t_[j] = t;
      tau_peak_[j] = std::max(tau_peak_[j], mag[j]);
    }
    bool over = false;
    for (long j = 0; j < n_; ++j) over = over || mag[j] > effort_limit_[j];
    if (over && failure_ == none) {
      Eigen::Index j;
      mag.cwiseQuotient(effort_limit_).maxCoeff(&j);
      fail(torque_limit, t, static_cast<int>(j));
      fail_value_ = tau_[j];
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
    q_min_ = q_min_.cwiseMin(theta_);
    q_max_ = q_max_.cwiseMax(theta_);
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
    c.t = static_cast<double>(k) / rate_;
    c.last = k == steps_total_;
    c.next = c.last ? ref_ : target(static_cast<double>(k + 1) / rate_);
    const Matrix3d rb = x_.rotation();
    xe_ = x_ * ee_;
    c.p_e = xe_.translation();
    c.r_e = xe_.rotation();
    c.sigma = std::numeric_limits<double>::quiet_NaN();  // NaN: not computed (the oracle's None)
    if (ref_.joint) {
      if (c.next.joint)
        rates_ = (c.next.q - ref_.q) * rate_ + kp_ * (ref_.q - theta_);
      else
        rates_ = kp_ * (ref_.q - theta_);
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
        v_ff = (c.next.p - ref_.p) * rate_;
        const bool same = c.last || (ref_.fixed_rotation_of >= 0 &&
                                     c.next.fixed_rotation_of == ref_.fixed_rotation_of);
        if (!same) {
          w_ff = pinocchio::log3(Matrix3d(c.next.r * ref_.r.transpose())) * rate_;
          w_zero = false;
        }
      }
      const Vector3d w_cmd = w_zero ? Vector3d(ko_ * e_ang) : Vector3d(w_ff + ko_ * e_ang);
      Vector6d cmd;
      cmd.head<3>() = rb.transpose() * Vector3d(v_ff + kp_ * e_lin);
      cmd.tail<3>() = rb.transpose() * w_cmd;
      c.sigma = solve(cmd);
      c.e_pos = std::sqrt(e_lin[0] * e_lin[0] + e_lin[1] * e_lin[1] + e_lin[2] * e_lin[2]);
      c.e_rot = std::sqrt(e_ang[0] * e_ang[0] + e_ang[1] * e_ang[1] + e_ang[2] * e_ang[2]);
      c.p_show = ref_.p;
      c.r_show = ref_.r;
      if (c.e_pos > max_err_pos_) max_err_pos_ = c.e_pos;
      if (c.e_rot > max_err_rot_) max_err_rot_ = c.e_rot;
    }
    c.limited = (rates_.cwiseAbs().cwiseProduct(inv_limit_)).maxCoeff() > 1.0;
    if (!std::isnan(c.sigma) && c.sigma < min_sigma_) min_sigma_ = c.sigma;
    for (long s : circle_steps_)
      if (s == k) snapshots_[k] = std::make_pair(x_, Vector3d(c.p_e));
    c.v0 = g_ * rates_;
    c.failing = false;
    if (!(c.e_pos <= bound_pos_ && c.e_rot <= bound_rot_)) {
      c.failing = true;
      if (std::isnan(c.e_pos) || std::isnan(c.e_rot))
        fail(internal, c.t, -1);
      else
        fail(!std::isnan(c.sigma) && c.sigma < threshold_ ? singular : tracking, c.t, -1);
      fail_e_pos_ = c.e_pos;
      fail_e_rot_ = c.e_rot;
      fail_sigma_ = c.sigma;
    }
    if (c.limited) {
      rate_limited_steps_ += 1;
      if (!c.failing) {  // the motors cannot: the mission as planned is not flyable
        Eigen::Index j;
        (rates_.cwiseAbs().cwiseQuotient(rate_limit_)).maxCoeff(&j);
        fail(rate_limit, c.t, static_cast<int>(j));
        c.failing = true;
      }
    }
  }

  // The rest of control step k_: the joint-limit look, the base's Magnus step.
  void finish_step() {
    Step& c = ctx_;
    const VectorXd theta_next = theta_ + dt_ * rates_;
    if (check_in_ > 0) {
      check_in_ -= 1;
    } else {
      const VectorXd room =
          (theta_next - lower_).cwiseMin(upper_ - theta_next).cwiseQuotient(max_step_);
      const double margin = room.minCoeff();
      if (margin < 0.0) {
        long j = 0;
        for (; j < n_; ++j)
          if (theta_next[j] < lower_[j] || theta_next[j] > upper_[j]) break;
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
    const Vector6d vm = base_twist(0.5 * (theta_ + theta_next), rates_);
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

  void fail(Failure f, double t, int j) {
    if (failure_ != none) return;
    failure_ = f;
    fail_t_ = t;
    fail_j_ = j;
  }

  pinocchio::Model model_, dyn_;
  pinocchio::Data data_, twist_, mom_, dyn_data_;
  long n_ = 0;
  int fid_ = 0;
  double rate_ = 0, dt_ = 0, kp_ = 0, ko_ = 0, damping_ = 0, threshold_ = 0, bound_pos_ = 0,
         bound_rot_ = 0;
  long steps_total_ = 0, decimation_ = 1;
  VectorXd lower_, upper_, rate_limit_, effort_limit_, inv_limit_, max_step_;
  std::vector<long> circle_steps_;
  std::vector<Part> parts_;
  std::vector<double> starts_;
  int last_part_ = 0;

  // The loop's state.
  long k_ = 0, steps_ = 0, check_in_ = 0;
  bool done_ = false, pending_ = false;
  Step ctx_;
  double t_reached_ = 0.0;
  SE3 x_, ee_, xe_, last_base_ = SE3::Identity();
  VectorXd theta_, rates_, prev_rates_, tau_, q_, q_twist_, q_dyn_, q_mom_;
  Matrix6x g_, jstar_;
  MatrixXd jac_;
  Vector3d com_base_, com0_;
  Target ref_;
  Eigen::PartialPivLU<MatrixXd> lu_, lu_twist_, lu_j_, lu_m_;
  Eigen::JacobiSVD<MatrixXd> svd_, sv_;
  VectorXd state_;

  // Statistics (Simulation._Stats).
  double max_err_pos_ = 0, max_err_rot_ = 0, min_sigma_ = std::numeric_limits<double>::infinity();
  long rate_limited_steps_ = 0;
  double max_momentum_ = 0, max_com_drift_ = 0;
  VectorXd tau_peak_, tau_peak_t_, q_min_, q_max_;
  bool tau_started_ = false;
  std::map<long, std::pair<SE3, Vector3d>> snapshots_;

  Failure failure_ = none;
  double fail_t_ = 0, fail_e_pos_ = 0, fail_e_rot_ = 0, fail_value_ = 0;
  double fail_sigma_ = std::numeric_limits<double>::quiet_NaN();
  int fail_j_ = -1;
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
      .def("stats", &MissionLoop::stats)
      .def("failure", &MissionLoop::failure)
      .add_property("steps", &MissionLoop::steps)
      .add_property("t_reached", &MissionLoop::t_reached)
      .def("state_layout", &MissionLoop::state_layout);
}
