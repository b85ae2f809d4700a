// Compiled rollout kernel of core/rollout.py: the same discrete scheme (eq. 18-19) and forward
// sensitivities, batched over torque profiles, on Pinocchio's own ABA / ABA derivatives / frame
// kinematics (header-only instantiation: no link against libpinocchio, so no ABI coupling with
// the Python wheel's build). core/rollout.py is the reference the tests compare against; the
// maths is stated once there (module docstring of core/rollout.py).
//
// Python API (all arrays C-contiguous float64 unless stated; outputs preallocated by the caller):
//   build(parents i64[J], codes i64[J], axes f64[J,3], placements f64[J,12] (R row-major, p),
//         inertias f64[J,13] (m, c, I row-major), armature f64[n], gravity f64[6] (lin, ang),
//         frame_parent int, frame_placement f64[12]) -> capsule
//   simulate(kernel, q0[n], dq0[n], applied[B,K,n], gain[B,K,n] | None, seg i64[N], dt, clamp,
//            limits[6,n], Q[B,N+1,n], V[B,N+1,n], X[B,NX,3], diverged u8[B],
//            SQ[B,N+1,n,Kn] | None, SV | None, SX[B,N+1,3,Kn] | None[, values]) -> None
//   (values: no sensitivities, but Q, V, X bit for bit those of a call with them; X[B,N+1,3])
// Joint codes: 0/1/2 revolute about x/y/z, 3 revolute about `axes`, 4/5/6 prismatic along
// x/y/z, 7 prismatic along `axes`.
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <cmath>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

namespace {

using pinocchio::Data;
using pinocchio::Model;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MapRowMat = Eigen::Map<RowMat>;
using MapVec = Eigen::Map<Eigen::VectorXd>;
using CMapVec = Eigen::Map<const Eigen::VectorXd>;

constexpr double kDivergenceSpeed = 1e4;  // core.rollout.DIVERGENCE_SPEED
const char* kCapsule = "reachable_space_ros.core._rollout.Kernel";

struct Kernel {
  Model model;
  Data data;
  pinocchio::FrameIndex fid = 0;
  int n = 0;
  std::mutex lock;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6;
  explicit Kernel(Model m, pinocchio::FrameIndex f)
      : model(std::move(m)), data(model), fid(f), n(model.nv), J6(6, model.nv) {}
};

// ------------------------------------------------------------------ buffers
struct Buf {
  Py_buffer view{};
  bool held = false;
  ~Buf() {
    if (held) PyBuffer_Release(&view);
  }
};

// A C-contiguous buffer of `itemsize` bytes per item with `count` items (count < 0: any).
bool get_buf(PyObject* obj, Buf& b, Py_ssize_t itemsize, Py_ssize_t count, bool writable,
             const char* name) {
  int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
  if (PyObject_GetBuffer(obj, &b.view, flags) != 0) return false;
  b.held = true;
  if (b.view.itemsize != itemsize || (count >= 0 && b.view.len != count * itemsize)) {
    PyErr_Format(PyExc_ValueError, "_rollout: %s has the wrong size or item type", name);
    return false;
  }
  return true;
}

double* dptr(Buf& b) { return static_cast<double*>(b.view.buf); }

pinocchio::SE3 se3_of(const double* a) {
  Eigen::Matrix3d R;
  R << a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8];
  return pinocchio::SE3(R, Eigen::Vector3d(a[9], a[10], a[11]));
}

void kernel_free(PyObject* cap) {
  delete static_cast<Kernel*>(PyCapsule_GetPointer(cap, kCapsule));
}

// ------------------------------------------------------------------ build
PyObject* build(PyObject*, PyObject* args) {
  PyObject *o_par, *o_codes, *o_axes, *o_pl, *o_in, *o_arm, *o_g, *o_fpl;
  long long fparent;
  if (!PyArg_ParseTuple(args, "OOOOOOOLO", &o_par, &o_codes, &o_axes, &o_pl, &o_in, &o_arm,
                        &o_g, &fparent, &o_fpl))
    return nullptr;
  Buf par, codes, axes, pl, in, arm, g, fpl;
  if (!get_buf(o_par, par, 8, -1, false, "parents")) return nullptr;
  const Py_ssize_t J = par.view.len / 8;
  if (!get_buf(o_codes, codes, 8, J, false, "codes") ||
      !get_buf(o_axes, axes, 8, 3 * J, false, "axes") ||
      !get_buf(o_pl, pl, 8, 12 * J, false, "placements") ||
      !get_buf(o_in, in, 8, 13 * J, false, "inertias") ||
      !get_buf(o_arm, arm, 8, J, false, "armature") ||
      !get_buf(o_g, g, 8, 6, false, "gravity") ||
      !get_buf(o_fpl, fpl, 8, 12, false, "frame_placement"))
    return nullptr;
  const auto* parents = static_cast<const long long*>(par.view.buf);
  const auto* jc = static_cast<const long long*>(codes.view.buf);
  const double* ax = dptr(axes);
  const double* P = dptr(pl);
  const double* I = dptr(in);
  try {
    Model model;
    for (Py_ssize_t j = 0; j < J; ++j) {
      const auto parent = static_cast<pinocchio::JointIndex>(parents[j]);
      if (parents[j] < 0 || parents[j] > j) throw std::invalid_argument("bad joint parent");
      const pinocchio::SE3 M = se3_of(P + 12 * j);
      const std::string name = "j" + std::to_string(j + 1);
      const Eigen::Vector3d axis(ax[3 * j], ax[3 * j + 1], ax[3 * j + 2]);
      pinocchio::JointIndex id;
      switch (jc[j]) {
        case 0: id = model.addJoint(parent, pinocchio::JointModelRX(), M, name); break;
        case 1: id = model.addJoint(parent, pinocchio::JointModelRY(), M, name); break;
        case 2: id = model.addJoint(parent, pinocchio::JointModelRZ(), M, name); break;
        case 3:
          id = model.addJoint(parent, pinocchio::JointModelRevoluteUnaligned(axis), M, name);
          break;
        case 4: id = model.addJoint(parent, pinocchio::JointModelPX(), M, name); break;
        case 5: id = model.addJoint(parent, pinocchio::JointModelPY(), M, name); break;
        case 6: id = model.addJoint(parent, pinocchio::JointModelPZ(), M, name); break;
        case 7:
          id = model.addJoint(parent, pinocchio::JointModelPrismaticUnaligned(axis), M, name);
          break;
        default: throw std::invalid_argument("unsupported joint code");
      }
      const double* y = I + 13 * j;
      Eigen::Matrix3d Ic;
      Ic << y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11], y[12];
      model.inertias[id] = pinocchio::Inertia(y[0], Eigen::Vector3d(y[1], y[2], y[3]), Ic);
    }
    model.armature = Eigen::Map<const Eigen::VectorXd>(dptr(arm), J);
    const double* gv = dptr(g);
    model.gravity = pinocchio::Motion(Eigen::Vector3d(gv[0], gv[1], gv[2]),
                                      Eigen::Vector3d(gv[3], gv[4], gv[5]));
    if (fparent < 0 || fparent > J) throw std::invalid_argument("bad frame parent");
    const auto fid = model.addFrame(pinocchio::Frame(
        "tip", static_cast<pinocchio::JointIndex>(fparent), se3_of(dptr(fpl)),
        pinocchio::OP_FRAME));
    auto* k = new Kernel(std::move(model), fid);
    PyObject* cap = PyCapsule_New(k, kCapsule, kernel_free);
    if (cap == nullptr) delete k;
    return cap;
  } catch (const std::exception& e) {
    PyErr_Format(PyExc_ValueError, "_rollout.build: %s", e.what());
    return nullptr;
  }
}

// ------------------------------------------------------------------ the rollout
struct Limits {
  const double *q_lo, *q_hi, *v_lo, *v_hi;
};

// Eq. 18 in core.simulation.TorqueSimulator.integrate's exact operation order.
void integrate(int n, const double* q, const double* v, const double* a, double dt, bool clamp,
               const Limits& L, double* q1, double* v1, double* v_free) {
  for (int i = 0; i < n; ++i) {
    double vn = v[i] + a[i] * dt;
    if (v_free != nullptr) v_free[i] = vn;
    if (clamp) vn = std::min(std::max(vn, L.v_lo[i]), L.v_hi[i]);
    double qn = q[i] + 0.5 * (v[i] + vn) * dt;
    if (clamp) {
      if (qn > L.q_hi[i]) {
        qn = L.q_hi[i];
        vn = std::min(vn, 0.0);
      } else if (qn < L.q_lo[i]) {
        qn = L.q_lo[i];
        vn = std::max(vn, 0.0);
      }
    }
    q1[i] = qn;
    v1[i] = vn;
  }
}

// core.rollout.Rollout._freeze: non-finite or too fast.
bool bad_state(int n, const double* q1, const double* v1) {
  double vmax = 0.0;
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(q1[i]) || !std::isfinite(v1[i])) return true;
    vmax = std::max(vmax, std::fabs(v1[i]));
  }
  return !(vmax <= kDivergenceSpeed);
}

void frame_position(Kernel& k, const double* q, double* x) {
  pinocchio::forwardKinematics(k.model, k.data, CMapVec(q, k.n));
  const auto& t = pinocchio::updateFramePlacement(k.model, k.data, k.fid).translation();
  x[0] = t[0];
  x[1] = t[1];
  x[2] = t[2];
}

struct Args {
  int B, K, n, N, NX;
  const double *q0, *dq0, *applied, *gain;
  const long long* seg;
  double dt;
  bool clamp;
  Limits L;
  double *Q, *V, *X, *SQ, *SV, *SX;
  unsigned char* div;
};

void run_plain(Kernel& k, const Args& a) {
  const int n = a.n, N = a.N;
  Eigen::VectorXd ddq(n);
  for (int b = 0; b < a.B; ++b) {
    double* Q = a.Q + static_cast<size_t>(b) * (N + 1) * n;
    double* V = a.V + static_cast<size_t>(b) * (N + 1) * n;
    std::copy(a.q0, a.q0 + n, Q);
    std::copy(a.dq0, a.dq0 + n, V);
    bool div = false;
    for (int s = 0; s < N; ++s) {
      const double* tau = a.applied + (static_cast<size_t>(b) * a.K + a.seg[s]) * n;
      double* q1 = Q + (s + 1) * n;
      double* v1 = V + (s + 1) * n;
      if (!div) {
        pinocchio::aba(k.model, k.data, CMapVec(Q + s * n, n), CMapVec(V + s * n, n),
                       CMapVec(tau, n));
        ddq = k.data.ddq;
        integrate(n, Q + s * n, V + s * n, ddq.data(), a.dt, a.clamp, a.L, q1, v1, nullptr);
        div = bad_state(n, q1, v1);
      }
      if (div) {
        std::copy(Q + s * n, Q + (s + 1) * n, q1);
        std::copy(V + s * n, V + (s + 1) * n, v1);
      }
    }
    a.div[b] = div ? 1 : 0;
    double* X = a.X + static_cast<size_t>(b) * a.NX * 3;
    if (a.NX == N + 1) {
      for (int s = 0; s <= N; ++s) frame_position(k, Q + s * n, X + 3 * s);
    } else {
      frame_position(k, Q + N * n, X);
    }
  }
}

// The world-convention rollout, with (Sens) or without the sensitivities SQ, SV, SX. Both modes
// run this one loop, so Q, V and X are bit for bit the same in both: the ABA in the world
// convention is the arithmetic of the ABA derivatives' ddq (and their oMi), and every other
// value operation is shared. Without them it costs about a third (a rollout whose gradient may
// not be needed, e.g. an optimiser's line-search trial point).
template <bool Sens>
void run_world(Kernel& k, const Args& a) {
  const int n = a.n, N = a.N, P = a.K * a.n;
  Model& model = k.model;
  Data& data = k.data;
  RowMat SA, sv1, sq1;
  Eigen::MatrixXd Minv;
  if constexpr (Sens) {
    SA.resize(n, P);
    sv1.resize(n, P);
    sq1.resize(n, P);
    Minv.resize(n, n);
  }
  Eigen::VectorXd ddq(n), v_free(n), q1(n), v1(n);
  const size_t rowQ = static_cast<size_t>(N + 1) * n;
  const size_t rowS = static_cast<size_t>(n) * P;
  for (int b = 0; b < a.B; ++b) {
    double* Q = a.Q + b * rowQ;
    double* V = a.V + b * rowQ;
    double* X = a.X + static_cast<size_t>(b) * (N + 1) * 3;
    double *SQb = nullptr, *SVb = nullptr, *SXb = nullptr;
    if constexpr (Sens) {
      SQb = a.SQ + static_cast<size_t>(b) * (N + 1) * rowS;
      SVb = a.SV + static_cast<size_t>(b) * (N + 1) * rowS;
      SXb = a.SX + static_cast<size_t>(b) * (N + 1) * 3 * P;
      std::fill(SQb, SQb + rowS, 0.0);
      std::fill(SVb, SVb + rowS, 0.0);
    }
    // step s's sensitivities (Sens only)
    const auto SQs = [&](int s) { return MapRowMat(SQb + s * rowS, n, P); };
    const auto SVs = [&](int s) { return MapRowMat(SVb + s * rowS, n, P); };
    std::copy(a.q0, a.q0 + n, Q);
    std::copy(a.dq0, a.dq0 + n, V);
    bool div = false;
    for (int s = 0; s <= N; ++s) {
      const double* qs = Q + s * n;
      const double* vs = V + s * n;
      const bool dyn = s < N && !div;
      const long long sg = dyn ? a.seg[s] : 0;
      const double* tau = a.applied + (static_cast<size_t>(b) * a.K + sg) * n;
      k.J6.setZero();
      if (dyn) {
        if constexpr (Sens) {  // its forward pass leaves oMi and the world Jacobians data.J
          pinocchio::computeABADerivatives(model, data, CMapVec(qs, n), CMapVec(vs, n),
                                           CMapVec(tau, n));
          pinocchio::updateFramePlacement(model, data, k.fid);
          pinocchio::getFrameJacobian(model, data, k.fid, pinocchio::LOCAL_WORLD_ALIGNED, k.J6);
        } else {
          pinocchio::aba(model, data, CMapVec(qs, n), CMapVec(vs, n), CMapVec(tau, n),
                         pinocchio::Convention::WORLD);
          pinocchio::updateFramePlacement(model, data, k.fid);
        }
      } else {
        pinocchio::computeFrameJacobian(model, data, CMapVec(qs, n), k.fid,
                                        pinocchio::LOCAL_WORLD_ALIGNED, k.J6);
      }
      const auto& t = data.oMf[k.fid].translation();
      X[3 * s] = t[0];
      X[3 * s + 1] = t[1];
      X[3 * s + 2] = t[2];
      if constexpr (Sens)
        MapRowMat(SXb + static_cast<size_t>(s) * 3 * P, 3, P).noalias() =
            k.J6.topRows<3>() * SQs(s);
      if (s == N) break;
      if (div) {
        std::copy(qs, qs + n, Q + (s + 1) * n);
        std::copy(vs, vs + n, V + (s + 1) * n);
        if constexpr (Sens) {
          SQs(s + 1) = SQs(s);
          SVs(s + 1) = SVs(s);
        }
        continue;
      }
      ddq = data.ddq;
      if constexpr (Sens) {
        Minv = data.Minv;
        Minv.triangularView<Eigen::StrictlyLower>() =
            Minv.transpose().triangularView<Eigen::StrictlyLower>();
        SA.noalias() = data.ddq_dq * SQs(s);
        SA.noalias() += data.ddq_dv * SVs(s);
        const double* gn = a.gain ? a.gain + (static_cast<size_t>(b) * a.K + sg) * n : nullptr;
        for (int i = 0; i < n; ++i)
          for (int j = 0; j < n; ++j)
            SA(i, sg * n + j) += gn ? Minv(i, j) * gn[j] : Minv(i, j);
      }
      integrate(n, qs, vs, ddq.data(), a.dt, a.clamp, a.L, q1.data(), v1.data(),
                v_free.data());
      if constexpr (Sens) {
        sv1 = SVs(s) + SA * a.dt;
        if (a.clamp)
          for (int i = 0; i < n; ++i)
            if (!(v_free[i] >= a.L.v_lo[i] && v_free[i] <= a.L.v_hi[i])) sv1.row(i).setZero();
        sq1 = SQs(s) + (0.5 * a.dt) * (SVs(s) + sv1);
        if (a.clamp) {
          for (int i = 0; i < n; ++i) {
            const double vc = std::min(std::max(v_free[i], a.L.v_lo[i]), a.L.v_hi[i]);
            const double qf = qs[i] + 0.5 * (vs[i] + vc) * a.dt;
            if (qf > a.L.q_hi[i] || qf < a.L.q_lo[i]) {
              sq1.row(i).setZero();
              if (v1[i] == 0.0) sv1.row(i).setZero();
            }
          }
        }
      }
      div = bad_state(n, q1.data(), v1.data());
      if (div) {
        std::copy(qs, qs + n, Q + (s + 1) * n);
        std::copy(vs, vs + n, V + (s + 1) * n);
        if constexpr (Sens) {
          SQs(s + 1) = SQs(s);
          SVs(s + 1) = SVs(s);
        }
      } else {
        std::copy(q1.data(), q1.data() + n, Q + (s + 1) * n);
        std::copy(v1.data(), v1.data() + n, V + (s + 1) * n);
        if constexpr (Sens) {
          SQs(s + 1) = sq1;
          SVs(s + 1) = sv1;
        }
      }
    }
    a.div[b] = div ? 1 : 0;
  }
}

PyObject* simulate(PyObject*, PyObject* args) {
  PyObject *o_k, *o_q0, *o_dq0, *o_ap, *o_gain, *o_seg, *o_lim, *o_Q, *o_V, *o_X, *o_div;
  PyObject *o_SQ, *o_SV, *o_SX;
  double dt;
  int clamp, values = 0;
  if (!PyArg_ParseTuple(args, "OOOOOOdpOOOOOOOO|p", &o_k, &o_q0, &o_dq0, &o_ap, &o_gain, &o_seg,
                        &dt, &clamp, &o_lim, &o_Q, &o_V, &o_X, &o_div, &o_SQ, &o_SV, &o_SX,
                        &values))
    return nullptr;
  auto* k = static_cast<Kernel*>(PyCapsule_GetPointer(o_k, kCapsule));
  if (k == nullptr) return nullptr;
  const int n = k->n;
  Buf q0, dq0, ap, gain, seg, lim, Q, V, X, dv, SQ, SV, SX;
  if (!get_buf(o_q0, q0, 8, n, false, "q0") || !get_buf(o_dq0, dq0, 8, n, false, "dq0") ||
      !get_buf(o_ap, ap, 8, -1, false, "applied") || !get_buf(o_seg, seg, 8, -1, false, "seg") ||
      !get_buf(o_lim, lim, 8, 6 * n, false, "limits") ||
      !get_buf(o_div, dv, 1, -1, true, "diverged"))
    return nullptr;
  Args a{};
  a.n = n;
  a.N = static_cast<int>(seg.view.len / 8);
  a.B = static_cast<int>(dv.view.len);
  if (a.B < 1 || a.N < 1 || ap.view.len % (8 * n * a.B) != 0) {
    PyErr_SetString(PyExc_ValueError, "_rollout: bad batch, step count or profile shape");
    return nullptr;
  }
  a.K = static_cast<int>(ap.view.len / (8 * n * a.B));
  const bool sens = o_SQ != Py_None;
  const Py_ssize_t cells = static_cast<Py_ssize_t>(a.B) * (a.N + 1) * n;
  if (!get_buf(o_Q, Q, 8, cells, true, "Q") || !get_buf(o_V, V, 8, cells, true, "V") ||
      !get_buf(o_X, X, 8, -1, true, "X"))
    return nullptr;
  a.NX = static_cast<int>(X.view.len / (8 * 3 * a.B));
  if (a.NX != a.N + 1 && !(a.NX == 1 && !sens && !values)) {
    PyErr_SetString(PyExc_ValueError, "_rollout: X must hold N + 1 (or 1) positions per row");
    return nullptr;
  }
  if (values && sens) {
    PyErr_SetString(PyExc_ValueError, "_rollout: values mode is without sensitivities");
    return nullptr;
  }
  if (o_gain != Py_None) {
    if (!get_buf(o_gain, gain, 8, ap.view.len / 8, false, "gain")) return nullptr;
    a.gain = dptr(gain);
  }
  if (sens) {
    const Py_ssize_t P = static_cast<Py_ssize_t>(a.K) * n;
    if (!get_buf(o_SQ, SQ, 8, cells * P, true, "SQ") ||
        !get_buf(o_SV, SV, 8, cells * P, true, "SV") ||
        !get_buf(o_SX, SX, 8, static_cast<Py_ssize_t>(a.B) * (a.N + 1) * 3 * P, true, "SX"))
      return nullptr;
    a.SQ = dptr(SQ);
    a.SV = dptr(SV);
    a.SX = dptr(SX);
  }
  const auto* sg = static_cast<const long long*>(seg.view.buf);
  for (int s = 0; s < a.N; ++s)
    if (sg[s] < 0 || sg[s] >= a.K) {
      PyErr_SetString(PyExc_ValueError, "_rollout: segment index out of range");
      return nullptr;
    }
  a.q0 = dptr(q0);
  a.dq0 = dptr(dq0);
  a.applied = dptr(ap);
  a.seg = sg;
  a.dt = dt;
  a.clamp = clamp != 0;
  const double* L = dptr(lim);
  a.L = Limits{L, L + n, L + 2 * n, L + 3 * n};
  a.Q = dptr(Q);
  a.V = dptr(V);
  a.X = dptr(X);
  a.div = static_cast<unsigned char*>(dv.view.buf);
  std::string err;
  Py_BEGIN_ALLOW_THREADS
  try {
    std::lock_guard<std::mutex> guard(k->lock);
    if (sens)
      run_world<true>(*k, a);
    else if (values)
      run_world<false>(*k, a);
    else
      run_plain(*k, a);
  } catch (const std::exception& e) {
    err = e.what();
  }
  Py_END_ALLOW_THREADS
  if (!err.empty()) {
    PyErr_Format(PyExc_RuntimeError, "_rollout.simulate: %s", err.c_str());
    return nullptr;
  }
  Py_RETURN_NONE;
}

PyMethodDef methods[] = {
    {"build", build, METH_VARARGS, "Build the kernel of one robot chain and frame."},
    {"simulate", simulate, METH_VARARGS, "Batched rollout (see core/rollout.py)."},
    {nullptr, nullptr, 0, nullptr}};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_rollout",
                      "Compiled rollout kernel of core/rollout.py (Pinocchio ABA derivatives).",
                      -1, methods};

}  // namespace

PyMODINIT_FUNC PyInit__rollout(void) { return PyModule_Create(&module); }
