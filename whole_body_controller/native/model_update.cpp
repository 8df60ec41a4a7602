// The controller's per-tick model update (whole_body_controller/robot_state.py, RobotState.update)
// in one C call: the same Pinocchio and coal functions the Python path calls through their
// bindings, on the same Model/Data/GeometryModel/GeometryData objects, writing into the state's
// NumPy buffers. What it saves is the bindings' glue (about twenty calls and the per-pair result
// reads a tick), not library work: benchmarks/controller_tick.py ("native_update" row).
//
// Built by setup.py as the optional extension whole_body_controller._model_update (a compiler and
// the cmeel headers: Pinocchio, coal, Boost, Eigen from cmeel-eigen); without it the Python path
// runs (test_native_model_update.py checks both give the same buffers bit for bit).
//
// The Python side (whole_body_controller/native_update.py) takes the C++ objects' addresses from
// Boost.Python (the pin module registered their converters), builds one Context and calls
// scc_model_update(context) through ctypes each tick.
#include <pinocchio/multibody.hpp>
#include <pinocchio/geometry.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/geometry.hpp>
#include <pinocchio/collision/distance.hpp>
#include <pinocchio/spatial.hpp>

#include <coal/config.hh>

#include <boost/python.hpp>

#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace bp = boost::python;
namespace pin = pinocchio;

namespace {

using Address = std::uintptr_t;

/// The layout of make_context's arguments and of Context: native_update.ABI must equal it (a
/// stale build from an older source is then not used). Bump both on any change of either.
constexpr int ABI = 3;

template <typename T> T* pointer(Address a) { return reinterpret_cast<T*>(a); }

template <typename T> Address address_of(const bp::object& o) {
  return reinterpret_cast<Address>(&static_cast<T&>(bp::extract<T&>(o)));
}

std::vector<long> longs(const bp::object& seq) {
  std::vector<long> out;
  for (long i = 0, n = bp::len(seq); i < n; ++i) out.push_back(bp::extract<long>(seq[i]));
  return out;
}

/// Everything one tick reads and writes: the Pinocchio objects (owned by the Python RobotState,
/// which outlives this context) and its buffers (C-ordered float64 NumPy arrays).
struct Context {
  const pin::Model* model;
  pin::Data* data;
  const pin::GeometryModel* geom_model;   // null: no obstacle
  pin::GeometryData* geom_data;
  const double* q;         // (nq,)
  const double* qd;        // (nv,)
  std::vector<pin::FrameIndex> frames;
  double* position;        // (F, 3)
  double* rotation;        // (F, 3, 3)
  double* jacobian;        // (F, 6, nv)
  double* velocity;        // (F, 6)
  double* bias;            // (F, 6)
  std::vector<pin::GeomIndex> obstacle_geoms;   // (K,) the obstacle centre's geometry object
  std::vector<std::size_t> pair_first;          // (K,) its first collision pair
  std::size_t pairs;                            // P pairs per obstacle
  const double* table;     // (K, 11) the obstacles' rows (ObstacleBatch): centre 0:3, radius 9
  const std::uint8_t* present;   // (K,) bool: the obstacle's row is given this tick
  double* distance;        // (K, P)
  double* witness;         // (K, P, 3)
  std::vector<pin::GeomIndex> pair_geoms;       // (P,) the robot primitive of pair p
  std::vector<double> bound_radius;             // (P,) its bounding sphere's radius
  double activation;       // activation distance: a pair beyond it + the radius is inactive
  std::uint8_t* far;       // (K,) out: every pair of the obstacle beyond its reach
  pin::Data::Matrix6x frame_jacobian;   // scratch for getFrameJacobian
};

/// The tick. RobotState.update's steps in its order: computeAllTerms with M symmetrised (as the
/// binding's computeAllTerms does), each frame's placement, LOCAL_WORLD_ALIGNED Jacobian,
/// velocity and classical acceleration; with obstacles, the geometry placements, then for each
/// present obstacle the broad phase (RobotState's: a pair whose bounding-sphere lower bound
/// exceeds the obstacle's reach gets that bound as its distance and the primitive's centre as
/// its witness, and no narrow phase) and coal's computeDistance for the other pairs, their
/// distances and robot witness points. Returns 0, or 1 if Pinocchio or coal threw (the caller
/// then runs the Python path, which raises the same error with its message).
extern "C" int scc_model_update(Context* c) {
  try {
    const pin::Model& m = *c->model;
    pin::Data& d = *c->data;
    const long nv = m.nv;
    Eigen::Map<const Eigen::VectorXd> q(c->q, m.nq), qd(c->qd, nv);
    d.M.fill(0.0);
    pin::computeAllTerms(m, d, q, qd);
    d.M.triangularView<Eigen::StrictlyLower>() = d.M.transpose().triangularView<Eigen::StrictlyLower>();
    const auto lwa = pin::LOCAL_WORLD_ALIGNED;
    for (std::size_t i = 0; i < c->frames.size(); ++i) {
      const pin::FrameIndex f = c->frames[i];
      const pin::SE3& oMf = pin::updateFramePlacement(m, d, f);
      double* pos = c->position + 3 * i;
      double* rot = c->rotation + 9 * i;
      for (int r = 0; r < 3; ++r) {
        pos[r] = oMf.translation()[r];
        for (int k = 0; k < 3; ++k) rot[3 * r + k] = oMf.rotation()(r, k);
      }
      c->frame_jacobian.setZero();
      pin::getFrameJacobian(m, d, f, lwa, c->frame_jacobian);
      double* jac = c->jacobian + 6 * nv * i;
      for (int r = 0; r < 6; ++r)
        for (long k = 0; k < nv; ++k) jac[nv * r + k] = c->frame_jacobian(r, k);
      const pin::Motion v = pin::getFrameVelocity(m, d, f, lwa);
      const pin::Motion a = pin::getFrameClassicalAcceleration(m, d, f, lwa);
      for (int r = 0; r < 6; ++r) {
        c->velocity[6 * i + r] = v.toVector()[r];
        c->bias[6 * i + r] = a.toVector()[r];
      }
    }
    if (c->geom_model == nullptr) return 0;
    pin::GeometryData& gd = *c->geom_data;
    pin::updateGeometryPlacements(m, d, *c->geom_model, gd);
    const std::size_t P = c->pairs;
    for (std::size_t k = 0; k < c->obstacle_geoms.size(); ++k) {
      if (!c->present[k]) continue;
      const Eigen::Map<const Eigen::Vector3d> centre(c->table + 11 * k);
      const double reach = c->activation + c->table[11 * k + 9];
      gd.oMg[c->obstacle_geoms[k]].translation(centre);
      bool far = true;
      for (std::size_t p = 0; p < P; ++p) {
        const Eigen::Vector3d& at = gd.oMg[c->pair_geoms[p]].translation();
        double* witness = c->witness + 3 * (P * k + p);
        const double dx = at[0] - centre[0], dy = at[1] - centre[1], dz = at[2] - centre[2];
        // (the Python path's expression, term by term: the same bound bit for bit)
        const double lower = std::sqrt(dx * dx + dy * dy + dz * dz) - c->bound_radius[p];
        if (lower > reach) {              // broad phase: inactive, no narrow phase
          c->distance[P * k + p] = lower;
          for (int r = 0; r < 3; ++r) witness[r] = at[r];
          continue;
        }
        far = false;
        const std::size_t pair = c->pair_first[k] + p;
        pin::computeDistance(*c->geom_model, gd, pair);
        const auto& res = gd.distanceResults[pair];
        c->distance[P * k + p] = res.min_distance;
        for (int r = 0; r < 3; ++r) witness[r] = res.nearest_points[0][r];
      }
      c->far[k] = far;
    }
    return 0;
  } catch (...) {   // nothing may cross the C boundary
    return 1;
  }
}

/// The frame task's orientation error log3(R_ref R^T) (eq. of FrameTask: ω̇^cmd's K_p,R term) by
/// Pinocchio's log3, for the compiled QP build (whole_body_controller/compiled.py calls it by its
/// address): ``ref`` and ``rot`` row-major 3x3, ``out`` (3,).
extern "C" void scc_rotation_error(const double* ref, const double* rot, double* out) {
  using Rotation = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
  const Eigen::Matrix3d r = Eigen::Map<const Rotation>(ref) * Eigen::Map<const Rotation>(rot).transpose();
  Eigen::Map<Eigen::Vector3d> error(out);
  error = pin::log3(r);
}

/// A new Context (its address; free it with free_context). ``buffers``: the addresses of q, q̇,
/// position, rotation, jacobian, velocity, bias, the obstacle table, present, distance, witness,
/// far, in that order; ``pair_geoms``/``bound_radius``: each pair's robot primitive and its
/// bounding radius; ``activation``: the activation distance; ``geom_model``/``geom_data`` None without obstacles. ``expect``: what the Python side
/// sees of the same objects (nq, nv, the address of data.M's NumPy view, the number of distance
/// results), compared before anything is written: a build whose view of the objects is not the
/// wheels' (another pin, other Eigen alignment) raises instead of writing anywhere.
Address make_context(const bp::object& model, const bp::object& data, const bp::object& geom_model,
                     const bp::object& geom_data, const bp::object& frames,
                     const bp::object& obstacle_geoms, const bp::object& pair_first,
                     std::size_t pairs, const bp::object& pair_geoms,
                     const bp::object& bound_radius, double activation,
                     const bp::object& buffers, const bp::object& expect) {
  auto c = std::make_unique<Context>();
  c->model = pointer<const pin::Model>(address_of<pin::Model>(model));
  c->data = pointer<pin::Data>(address_of<pin::Data>(data));
  const bool geometry = !geom_model.is_none();
  c->geom_model = geometry ? pointer<const pin::GeometryModel>(address_of<pin::GeometryModel>(geom_model)) : nullptr;
  c->geom_data = geometry ? pointer<pin::GeometryData>(address_of<pin::GeometryData>(geom_data)) : nullptr;
  for (long f : longs(frames)) c->frames.push_back(static_cast<pin::FrameIndex>(f));
  for (long g : longs(obstacle_geoms)) c->obstacle_geoms.push_back(static_cast<pin::GeomIndex>(g));
  for (long p : longs(pair_first)) c->pair_first.push_back(static_cast<std::size_t>(p));
  c->pairs = pairs;
  c->activation = activation;
  for (long g : longs(pair_geoms)) c->pair_geoms.push_back(static_cast<pin::GeomIndex>(g));
  for (long i = 0, n = bp::len(bound_radius); i < n; ++i)
    c->bound_radius.push_back(bp::extract<double>(bound_radius[i]));
  const std::vector<long> b = longs(buffers);
  c->q = pointer<const double>(b.at(0));
  c->qd = pointer<const double>(b.at(1));
  c->position = pointer<double>(b.at(2));
  c->rotation = pointer<double>(b.at(3));
  c->jacobian = pointer<double>(b.at(4));
  c->velocity = pointer<double>(b.at(5));
  c->bias = pointer<double>(b.at(6));
  c->table = pointer<const double>(b.at(7));
  c->present = pointer<const std::uint8_t>(b.at(8));
  c->distance = pointer<double>(b.at(9));
  c->witness = pointer<double>(b.at(10));
  c->far = pointer<std::uint8_t>(b.at(11));
  const std::vector<long> e = longs(expect);
  const std::size_t results = geometry ? c->geom_data->distanceResults.size() : 0;
  if (e.size() != 4 || e[0] != c->model->nq || e[1] != c->model->nv
      || static_cast<Address>(e[2]) != reinterpret_cast<Address>(c->data->M.data())
      || static_cast<std::size_t>(e[3]) != results)
    throw std::runtime_error("the objects seen from C++ are not the ones seen from Python "
                             "(nq, nv, data.M, distance results differ): another pin build?");
  for (long f : longs(frames))
    if (f < 0 || f >= c->model->nframes) throw std::out_of_range("frame index");
  for (std::size_t k = 0; k < c->pair_first.size(); ++k)
    if (c->pair_first[k] + pairs > results) throw std::out_of_range("collision pair index");
  if (geometry && (c->pair_geoms.size() != pairs || c->bound_radius.size() != pairs))
    throw std::invalid_argument("one primitive and one bounding radius per pair");
  for (pin::GeomIndex g : c->pair_geoms)
    if (geometry && g >= c->geom_model->ngeoms) throw std::out_of_range("geometry index");
  c->frame_jacobian = pin::Data::Matrix6x::Zero(6, c->model->nv);
  return reinterpret_cast<Address>(c.release());
}

void free_context(Address c) { delete pointer<Context>(c); }

Address update_address() { return reinterpret_cast<Address>(&scc_model_update); }

Address rotation_error_address() { return reinterpret_cast<Address>(&scc_rotation_error); }

/// (ABI, the Pinocchio and coal versions of the headers this was built against).
bp::tuple build_info() { return bp::make_tuple(ABI, std::string(PINOCCHIO_VERSION), std::string(COAL_VERSION)); }

}  // namespace

BOOST_PYTHON_MODULE(_model_update) {
  bp::def("make_context", make_context);
  bp::def("free_context", free_context);
  bp::def("update_address", update_address);
  bp::def("rotation_error_address", rotation_error_address);
  bp::def("build_info", build_info);
}
