// bench/kinematics.py's reference evaluation in C++: the least one free-floating evaluation
// costs, computeCentroidalMap (forward kinematics, the joints' Jacobian columns, A_G) +
// getFrameJacobian (the probe's, read off those columns) + one 6×6 LU of the base block solved
// for the arm's columns (A_b⁻¹ A_m = −G), the model, data, q and every array kept. The LU is the
// core's (native/lu6.hpp), so that the bound counts what the core's evaluation must do; Eigen's
// PartialPivLU (the same floats) is timed beside it. A control
// step needs two evaluations (its midpoint and its end), so 1 / (2 × this time) bounds what the
// compiled mission loop (native/mission_loop.cpp, linked against the same libraries) can reach.

#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <Eigen/Dense>
#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <Python.h>
#include <time.h>

#include <algorithm>
#include <limits>
#include <stdexcept>

#include "lu6.hpp"  // native/: the core's own 6×6 LU

namespace bp = boost::python;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

namespace {

double thread_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

class Reference {
 public:
  Reference(const pinocchio::Model& model, long frame, const Eigen::VectorXd& q)
      : model_(model), data_(model), q_(q), jac_(Matrix6x::Zero(6, model.nv)),
        x_(Matrix6x::Zero(6, model.nv - 6)) {
    if (frame < 0 || frame >= model_.nframes) throw std::invalid_argument("not a frame of the model");
    if (q_.size() != model_.nq) throw std::invalid_argument("q: not the model's nq");
    frame_ = static_cast<pinocchio::FrameIndex>(frame);
  }

  // `eigen`: Eigen's PartialPivLU (fixed-size) instead of the core's Lu6 (the same floats).
  void once(bool eigen) {
    const auto& a = pinocchio::computeCentroidalMap(model_, data_, q_);
    pinocchio::getFrameJacobian(model_, data_, frame_, pinocchio::LOCAL_WORLD_ALIGNED, jac_);
    if (eigen) {
      eigen_lu_.compute(a.leftCols<6>());
      x_.noalias() = eigen_lu_.solve(a.rightCols(model_.nv - 6));
    } else {
      lu_.compute(a.leftCols<6>());
      x_ = a.rightCols(model_.nv - 6);
      lu_.solve_in_place(x_);
    }
  }

  // (A_G, the probe's Jacobian, A_b⁻¹ A_m) of one evaluation, for the test against Pinocchio's
  // Python bindings.
  bp::tuple evaluate(bool eigen) {
    once(eigen);
    return bp::make_tuple(Eigen::MatrixXd(data_.Ag), Eigen::MatrixXd(jac_), Eigen::MatrixXd(x_));
  }

  // Seconds of this thread's CPU for one evaluation: the least, over `repeat` runs, of `number`
  // evaluations in a row, the GIL let go.
  double seconds(long number, long repeat, bool eigen) {
    if (number < 1 || repeat < 1) throw std::invalid_argument("number and repeat: at least 1");
    PyThreadState* state = PyEval_SaveThread();
    double best = std::numeric_limits<double>::infinity();
    for (long r = 0; r < repeat; ++r) {
      const double started = thread_seconds();
      for (long i = 0; i < number; ++i) once(eigen);
      best = std::min(best, thread_seconds() - started);
    }
    PyEval_RestoreThread(state);
    return best / static_cast<double>(number);
  }

 private:
  pinocchio::Model model_;
  pinocchio::Data data_;
  Eigen::VectorXd q_;
  pinocchio::FrameIndex frame_ = 0;
  Matrix6x jac_, x_;
  Lu6 lu_;
  Eigen::PartialPivLU<Matrix6d> eigen_lu_;
};

}  // namespace

BOOST_PYTHON_MODULE(_reference) {
  eigenpy::enableEigenPy();
  bp::class_<Reference, boost::noncopyable>(
      "Reference", "bench/kinematics.py's reference evaluation, compiled.",
      bp::init<const pinocchio::Model&, long, const Eigen::VectorXd&>(
          bp::args("self", "model", "frame", "q")))
      .def("evaluate", &Reference::evaluate, (bp::arg("self"), bp::arg("eigen") = false))
      .def("seconds", &Reference::seconds,
           (bp::arg("self"), bp::arg("number"), bp::arg("repeat"), bp::arg("eigen") = false));
}
