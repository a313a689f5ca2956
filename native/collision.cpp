// The collision check's broad phase, compiled: services/collision/checker.py's exhaustive
// check (every monitored pair through coal) is the oracle, tests/test_collision_sweep.py
// compares them state by state.
//
// Per state: the shapes' placements (Pinocchio's updateGeometryPlacements), a lower bound of
// every pair's signed distance from a capsule around each shape (segment distance minus the
// radii; a shape inside its capsule is never nearer than the capsule, nor deeper into
// another), then coal's exact distance (Pinocchio's computeDistance, the very call
// computeDistances makes for each pair) in increasing order of bound, until every pair left
// is bounded above both the safety clearance and the k-th nearest exact distance. Pairs left
// keep their bound: they can neither be below the margin nor among the k closest.
//
// The floats are the oracle's only if a distance is a function of the pose alone: Pinocchio
// turns coal's cached GJK guess on for every pair, which makes a pair's distance depend (by
// µm) on the poses it was last computed at, so a pair skipped here would start from another
// guess than in the oracle. The collision world turns it off for both (services/collision/
// world.py); this class checks it did.

#include <pinocchio/algorithm/geometry.hpp>
#include <pinocchio/collision/distance.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/geometry.hpp>
#include <pinocchio/multibody/model.hpp>

#include <coal/shape/geometric_shapes.h>

#include <Eigen/Dense>
#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "nogil.hpp"

namespace bp = boost::python;

namespace {

using Eigen::Vector3d;
using Eigen::VectorXd;

// How much a bound must clear a threshold before its pair is skipped: far above the rounding
// of the bound itself and coal's tolerance on a distance (GJK's 1e-6 by default), far below
// any clearance that matters.
constexpr double SLACK = 1e-5;

// A capsule around a shape, in the shape's frame: the segment c ± h·u, radius r.
struct Capsule {
  Vector3d c = Vector3d::Zero(), u = Vector3d::UnitZ();
  double h = 0, r = 0;
};

Capsule enclosing(coal::CollisionGeometry& g) {
  Capsule cap;
  if (const auto* s = dynamic_cast<const coal::Sphere*>(&g)) {
    cap.r = s->radius;
  } else if (const auto* c = dynamic_cast<const coal::Cylinder*>(&g)) {
    cap.h = c->halfLength, cap.r = c->radius;  // coal's cylinders and capsules lie along z
  } else if (const auto* p = dynamic_cast<const coal::Capsule*>(&g)) {
    cap.h = p->halfLength, cap.r = p->radius;
  } else if (const auto* b = dynamic_cast<const coal::Box*>(&g)) {
    // Along the longest side if that encloses in less volume than the sphere of the corners.
    const Vector3d s = b->halfSide;
    Eigen::Index k;
    s.maxCoeff(&k);
    const double side = std::sqrt(s.squaredNorm() - s[k] * s[k]), corner = s.norm();
    if (2.0 * s[k] * side * side + 4.0 / 3.0 * side * side * side < 4.0 / 3.0 * corner * corner * corner) {
      cap.u = Vector3d::Unit(k), cap.h = s[k], cap.r = side;
    } else {
      cap.r = corner;
    }
  } else {  // anything else: the sphere around its local box
    g.computeLocalAABB();
    cap.c = g.aabb_local.center();
    cap.r = 0.5 * (g.aabb_local.max_ - g.aabb_local.min_).norm();
  }
  if (const auto* s = dynamic_cast<const coal::ShapeBase*>(&g)) cap.r += s->getSweptSphereRadius();
  return cap;
}

double clamp01(double x) { return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x); }

// The distance between segments [p1, q1] and [p2, q2] (Ericson, Real-Time Collision
// Detection, 5.1.9): from two points on them, so never below the true one but by rounding.
double segment_distance(const Vector3d& p1, const Vector3d& q1, const Vector3d& p2, const Vector3d& q2) {
  const Vector3d d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double tiny = 1e-24;  // a point, not a segment
  double s = 0.0, t = 0.0;
  if (a <= tiny && e <= tiny) return r.norm();
  if (a <= tiny) {
    t = clamp01(f / e);
  } else {
    const double c = d1.dot(r);
    if (e <= tiny) {
      s = clamp01(-c / a);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > 0.0 ? clamp01((b * f - c * e) / denom) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0, s = clamp01(-c / a);
      } else if (t > 1.0) {
        t = 1.0, s = clamp01((b - c) / a);
      }
    }
  }
  return ((p1 + s * d1) - (p2 + t * d2)).norm();
}

class PairSweep {
 public:
  PairSweep(bp::object model, bp::object geometry, bp::object data, double margin, long closest)
      : model_obj_(model), geometry_obj_(geometry), data_obj_(data),
        model_(bp::extract<pinocchio::Model&>(model)()),
        geometry_(bp::extract<pinocchio::GeometryModel&>(geometry)()),
        gdata_(bp::extract<pinocchio::GeometryData&>(data)()),
        data_(model_), floor_(std::max(margin, 0.0)) {
    const std::size_t n = geometry_.collisionPairs.size();
    if (n == 0) throw std::invalid_argument("collision sweep: no pair to check");
    if (gdata_.distanceRequests.size() != n || gdata_.oMg.size() != geometry_.ngeoms)
      throw std::invalid_argument("collision sweep: the geometry data is not the geometry model's");
    if (closest < 1) throw std::invalid_argument("collision sweep: closest must be >= 1");
    q_.resize(model_.nq);
    closest_ = std::min<std::size_t>(static_cast<std::size_t>(closest), n);
    for (std::size_t k = 0; k < n; ++k) {
      const auto& req = gdata_.distanceRequests[k];
      COAL_COMPILER_DIAGNOSTIC_PUSH
      COAL_COMPILER_DIAGNOSTIC_IGNORED_DEPRECECATED_DECLARATIONS
      const bool warm = req.enable_cached_gjk_guess;
      COAL_COMPILER_DIAGNOSTIC_POP
      if (warm || req.gjk_initial_guess == coal::GJKInitialGuess::CachedGuess)
        throw std::invalid_argument("collision sweep: pair " + std::to_string(k) +
                                    " warm-starts GJK (its distance would depend on the previous poses)");
    }
    for (const auto& g : geometry_.geometryObjects) capsules_.push_back(enclosing(*g.geometry));
    ends_.resize(geometry_.ngeoms);
    bound_.resize(n);
    order_.resize(n);
  }

  // (distances, nearest, exact) at configuration q (a list, tuple or array of model.nq
  // floats): distances of every pair (exact where it can matter, a lower
  // bound elsewhere), the `closest` nearest as [(pair, distance, point on a, point on b)],
  // nearest first (ties by pair index), and how many pairs got an exact distance.
  bp::tuple check(const bp::object& q) {
    read_configuration(q);
    const std::size_t n = bound_.size();
    VectorXd d(static_cast<Eigen::Index>(n));
    long exact = 0;
    {
      const NoGil unlocked;  // pure C++ from here to the results
      pinocchio::updateGeometryPlacements(model_, data_, geometry_, gdata_, q_);
      bounds();
      for (std::size_t k = 0; k < n; ++k) order_[k] = k;
      std::sort(order_.begin(), order_.end(), [this](std::size_t i, std::size_t j) {
        return bound_[i] < bound_[j] || (bound_[i] == bound_[j] && i < j);
      });
      for (std::size_t k = 0; k < n; ++k) d[static_cast<Eigen::Index>(k)] = bound_[k];
      best_.clear();  // the nearest exact ones so far, (distance, pair) ascending
      for (const std::size_t k : order_) {
        if (best_.size() == closest_ && bound_[k] > std::max(floor_, best_.back().first) + SLACK) break;
        const double v = pinocchio::computeDistance(geometry_, gdata_, k).min_distance;
        d[static_cast<Eigen::Index>(k)] = v;
        ++exact;
        const std::pair<double, std::size_t> e(v, k);
        if (best_.size() < closest_ || e < best_.back()) {
          if (best_.size() == closest_) best_.pop_back();
          best_.insert(std::upper_bound(best_.begin(), best_.end(), e), e);
        }
      }
    }
    bp::list nearest;
    for (const auto& [v, k] : best_) {
      const auto& r = gdata_.distanceResults[k];
      nearest.append(bp::make_tuple(k, v, point(r.nearest_points[0]), point(r.nearest_points[1])));
    }
    return bp::make_tuple(d, nearest, exact);
  }

  // The lower bounds of the last `check` (for the tests: never above an exact distance).
  VectorXd last_bounds() const { return Eigen::Map<const VectorXd>(bound_.data(), static_cast<Eigen::Index>(bound_.size())); }

 private:
  // q from a list or tuple read in place (the checker's: no numpy array built per state), or
  // from anything eigenpy converts.
  void read_configuration(const bp::object& q) {
    PyObject* o = q.ptr();
    const auto wrong = [this](long n) {
      return std::invalid_argument("collision sweep: q has " + std::to_string(n) + " values, the model " +
                                   std::to_string(model_.nq));
    };
    if (PyList_Check(o) || PyTuple_Check(o)) {
      const Py_ssize_t n = PySequence_Fast_GET_SIZE(o);
      if (n != model_.nq) throw wrong(static_cast<long>(n));
      PyObject** items = PySequence_Fast_ITEMS(o);
      for (Py_ssize_t i = 0; i < n; ++i) {
        const double v = PyFloat_AsDouble(items[i]);
        if (v == -1.0 && PyErr_Occurred()) bp::throw_error_already_set();
        q_[i] = v;
      }
      return;
    }
    bp::extract<VectorXd> x(q);
    if (!x.check()) throw std::invalid_argument("collision sweep: q is not a sequence of floats");
    const VectorXd v = x();
    if (v.size() != model_.nq) throw wrong(static_cast<long>(v.size()));
    q_ = v;
  }

  static bp::list point(const Vector3d& p) {
    bp::list l;
    l.append(p[0]), l.append(p[1]), l.append(p[2]);
    return l;
  }

  void bounds() {
    for (std::size_t i = 0; i < capsules_.size(); ++i) {
      const auto& M = gdata_.oMg[i];
      const Capsule& c = capsules_[i];
      const Vector3d mid = M.act(c.c), half = M.rotation() * (c.h * c.u);
      ends_[i] = {mid - half, mid + half};
    }
    for (std::size_t k = 0; k < bound_.size(); ++k) {
      const auto& cp = geometry_.collisionPairs[k];
      const auto& a = ends_[cp.first];
      const auto& b = ends_[cp.second];
      bound_[k] = segment_distance(a.first, a.second, b.first, b.second) - capsules_[cp.first].r -
                  capsules_[cp.second].r;
    }
  }

  bp::object model_obj_, geometry_obj_, data_obj_;  // kept alive: the references below are theirs
  const pinocchio::Model& model_;
  const pinocchio::GeometryModel& geometry_;
  pinocchio::GeometryData& gdata_;
  pinocchio::Data data_;
  VectorXd q_;
  double floor_;  // every pair whose bound is at or below it gets an exact distance (margin, contact)
  std::size_t closest_ = 1;
  std::vector<Capsule> capsules_;
  std::vector<std::pair<Vector3d, Vector3d>> ends_;
  std::vector<double> bound_;
  std::vector<std::size_t> order_;
  std::vector<std::pair<double, std::size_t>> best_;
};

}  // namespace

// Registered from the one BOOST_PYTHON_MODULE (native/mission_loop.cpp).
void export_collision() {
  bp::class_<PairSweep, boost::noncopyable>(
      "PairSweep", "The collision check's broad phase (services.collision.sweep).",
      bp::init<bp::object, bp::object, bp::object, double, long>(
          bp::args("self", "model", "geometry", "geometry_data", "margin", "closest")))
      .def("check", &PairSweep::check, bp::args("self", "q"))
      .def("last_bounds", &PairSweep::last_bounds);
}
