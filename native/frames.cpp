// A recording's /tf, compiled: services/recorder/foxglove.py's FrameTree (Pinocchio's Python
// bindings, an SE3 object and a product or two per link, then its protobuf written by
// TransformsEncoder) is the oracle; tests/test_foxglove.py compares the two state by state,
// bit for bit and byte for byte.
//
// Per state: forwardKinematics, then for each moving link its parent link -> child link
// transform, left * liMi[joint] * right (left: parent link frame -> joint frame, right: joint
// frame -> child link frame, either absent when it is the identity), as x, y, z and the
// quaternion x, y, z, w that Pinocchio's SE3ToXYZQUAT gives (Eigen's quaternion of the
// rotation matrix, assigned the same way). Then foxglove.FrameTransforms in protobuf as
// TransformsEncoder writes it: per frame a FrameTransform (field 1) of its stamp (field 1:
// sec, nsec, each left out at 0), the names (fields 2, 3, written by Python once), the
// translation (4) and the rotation (5), each double left out at 0 or -0.0.

#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <Eigen/Dense>
#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace bp = boost::python;

namespace {

using pinocchio::SE3;
using RowsXd = Eigen::MatrixXd;  // n x 7 (a numpy array, through eigenpy)

void varint(std::string& out, uint64_t n) {
  while (n > 0x7F) {
    out += static_cast<char>((n & 0x7F) | 0x80);
    n >>= 7;
  }
  out += static_cast<char>(n);
}

// A Vector3's or Quaternion's fields (tags 0x09, 0x11, ...: fields 1.., 64-bit), zeros left out.
std::string doubles(const double* v, int n) {
  std::string out;
  for (int i = 0; i < n; ++i) {
    if (v[i] != 0.0 || std::isnan(v[i])) {  // Python's `if v:` (nan is true, -0.0 false)
      out += static_cast<char>(0x09 + 8 * i);
      char b[8];
      std::memcpy(b, &v[i], 8);  // little-endian, as struct's "<d"
      out.append(b, 8);
    }
  }
  return out;
}

// A FrameTransform's fields after its stamp: names, then translation and rotation of xyzquat.
std::string rest(const std::string& names, const double* xyzquat) {
  const std::string t = doubles(xyzquat, 3), r = doubles(xyzquat + 3, 4);
  std::string out = names;
  out += '\x22';
  out += static_cast<char>(t.size());
  out += t;
  out += '\x2a';
  out += static_cast<char>(r.size());
  out += r;
  return out;
}

class FrameTf {
 public:
  // links: (joint index, left SE3 or None, right SE3 or None, names) per moving link, in order;
  // base_names and fixed_rests: the world -> base frame's names, the fixed frames' rests.
  FrameTf(const pinocchio::Model& model, const bp::object& links, const bp::object& base_names,
          const bp::object& fixed_rests)
      : model_(model), data_(model_), base_names_(bp::extract<std::string>(base_names)) {
    const Py_ssize_t n = bp::len(links);
    for (Py_ssize_t i = 0; i < n; ++i) {
      const bp::object m = links[i];
      Link link;
      link.joint = bp::extract<int>(m[0]);
      if (link.joint < 1 || link.joint >= model_.njoints) {
        throw std::invalid_argument("FrameTf: a joint index outside the model");
      }
      if (!bp::object(m[1]).is_none()) link.left = bp::extract<SE3>(m[1])();
      if (!bp::object(m[2]).is_none()) link.right = bp::extract<SE3>(m[2])();
      link.names = bp::extract<std::string>(m[3]);
      links_.push_back(link);
    }
    for (Py_ssize_t i = 0; i < bp::len(fixed_rests); ++i) {
      fixed_.push_back(bp::extract<std::string>(fixed_rests[i]));
    }
  }

  // One row (x, y, z, qx, qy, qz, qw) per moving link at configuration q.
  Eigen::MatrixXd xyzquats(const Eigen::VectorXd& q) {
    kinematics(q);
    Eigen::MatrixXd out(static_cast<Eigen::Index>(links_.size()), 7);
    for (size_t i = 0; i < links_.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = row(i).transpose();
    return out;
  }

  // The FrameTransforms at log time ns: world -> base (`base`, x y z qx qy qz qw), the moving
  // links at q, the fixed frames.
  bp::object encode(const Eigen::VectorXd& q, const Eigen::VectorXd& base, int64_t ns) {
    if (base.size() != 7) throw std::invalid_argument("FrameTf: the base is x, y, z, qx, qy, qz, qw");
    if (ns < 0) throw std::invalid_argument("FrameTf: a log time before 1970");
    kinematics(q);
    const uint64_t sec = static_cast<uint64_t>(ns) / 1000000000u, nsec = static_cast<uint64_t>(ns) % 1000000000u;
    if (sec > 0xFFFFFFFFu) {  // OverflowError, as the SDK's and the Python path's
      PyErr_SetString(PyExc_OverflowError,
                      ("a foxglove Timestamp's sec is 32-bit: " + std::to_string(sec)).c_str());
      bp::throw_error_already_set();
    }
    std::string body;
    if (sec) body += '\x08', varint(body, sec);
    if (nsec) body += '\x10', varint(body, nsec);
    std::string stamp = "\x0a";
    varint(stamp, body.size());
    stamp += body;
    std::string out;
    auto frame = [&](const std::string& r) {
      out += '\x0a';
      varint(out, stamp.size() + r.size());
      out += stamp;
      out += r;
    };
    frame(rest(base_names_, base.data()));
    for (size_t i = 0; i < links_.size(); ++i) {
      const Eigen::Matrix<double, 7, 1> x = row(i);
      frame(rest(links_[i].names, x.data()));
    }
    for (const std::string& r : fixed_) frame(r);
    PyObject* bytes = PyBytes_FromStringAndSize(out.data(), static_cast<Py_ssize_t>(out.size()));
    if (bytes == nullptr) bp::throw_error_already_set();
    return bp::object(bp::handle<>(bytes));
  }

 private:
  struct Link {
    int joint = 0;
    std::optional<SE3> left, right;
    std::string names;
  };

  void kinematics(const Eigen::VectorXd& q) {
    if (q.size() != model_.nq) throw std::invalid_argument("FrameTf: q is not of the model's nq");
    pinocchio::forwardKinematics(model_, data_, q);
  }

  Eigen::Matrix<double, 7, 1> row(size_t i) const {
    const Link& l = links_[i];
    SE3 rel = data_.liMi[l.joint];
    if (l.left) rel = *l.left * rel;
    if (l.right) rel = rel * *l.right;
    Eigen::Matrix<double, 7, 1> res;  // as pinocchio's se3ToXYZQUAT
    res.head<3>() = rel.translation();
    Eigen::Map<SE3::Quaternion>(res.tail<4>().data()) = rel.rotation();
    return res;
  }

  pinocchio::Model model_;  // a copy: the Python model may go before this
  pinocchio::Data data_;
  std::string base_names_;
  std::vector<Link> links_;
  std::vector<std::string> fixed_;
};

}  // namespace

// Registered from the one BOOST_PYTHON_MODULE (native/mission_loop.cpp).
void export_frames() {
  bp::class_<FrameTf, boost::noncopyable>(
      "FrameTf", "A recording's /tf (services.recorder.foxglove.FrameTree).",
      bp::init<const pinocchio::Model&, bp::object, bp::object, bp::object>(
          bp::args("self", "model", "links", "base_names", "fixed_rests")))
      .def("xyzquats", &FrameTf::xyzquats, bp::args("self", "q"))
      .def("encode", &FrameTf::encode, bp::args("self", "q", "base", "ns"));
}
