// modbot_kdl._kdl: RobotModel's KDL solvers called from Python with whole arrays.
//
// PyKDL's bindings move one number per call, which costs more than KDL's own RNE on a 6-joint
// arm. Here a Model owns the same KDL::Chain the Python side built (rebuilt from the per-segment
// floats of kdl_chain.SegmentSpec, so the numbers are bit-for-bit PyKDL's), its solvers and its
// JntArrays. Each call (METH_FASTCALL) reads its joint vectors straight from 1-D float64 numpy
// arrays (numpy's C API: cheaper than asking a fresh view for its buffer), from any other float64
// buffer, or from a list / tuple of numbers; checks length and finiteness; and returns a new numpy
// array. Anything else raises TypeError / ValueError, on which RobotModel converts and checks the
// input in Python (its ModelError names the joint) and retries.
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include <kdl/chain.hpp>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/chainjnttojacsolver.hpp>

namespace {

// kdl_chain.KdlChain.tables(): per segment the joint type, origin (3), axis (3), tip rotation (9,
// row-major) and tip position (3); per inertia term its segment, mass, centre of mass (3) and
// Ixx Iyy Izz Ixy Ixz Iyz at it.
constexpr Py_ssize_t SEGMENT_FIELDS = 19;
constexpr Py_ssize_t TERM_FIELDS = 11;

struct Solvers {
    KDL::Chain chain;
    unsigned n;
    std::unique_ptr<KDL::ChainFkSolverPos_recursive> fk;
    std::unique_ptr<KDL::ChainJntToJacSolver> jac;
    std::unique_ptr<KDL::ChainIdSolver_RNE> rne;
    std::unique_ptr<KDL::ChainDynParam> dyn;
    KDL::JntArray q, qd, qdd, tau;
    KDL::Wrenches wrenches;
    KDL::Jacobian J;
    KDL::JntSpaceInertiaMatrix M;
};

struct Model {
    PyObject_HEAD
    Solvers* s;
};

// A C-contiguous float64 buffer of the given number of columns; rows returned, -1 on error.
Py_ssize_t table(PyObject* obj, Py_buffer* view, Py_ssize_t columns, const char* what) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    if (std::strcmp(view->format, "d") != 0 || view->ndim != 2 || view->shape[1] != columns) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous float64 array of %zd columns", what, columns);
        return -1;
    }
    return view->shape[0];
}

// Reads a vector of n finite numbers (a float64 array or buffer, a list / tuple of numbers) into out.
bool read_vector(PyObject* obj, double* out, Py_ssize_t n, const char* what) {
    if (PyList_CheckExact(obj) || PyTuple_CheckExact(obj)) {
        Py_ssize_t size = PySequence_Fast_GET_SIZE(obj);
        if (size != n) {
            PyErr_Format(PyExc_ValueError, "%s has %zd values, %zd needed", what, size, n);
            return false;
        }
        PyObject** items = PySequence_Fast_ITEMS(obj);
        for (Py_ssize_t i = 0; i < n; ++i) {
            if (PyUnicode_Check(items[i]) || PyBytes_Check(items[i])) {
                PyErr_Format(PyExc_TypeError, "%s[%zd] is not a number", what, i);
                return false;
            }
            out[i] = PyFloat_AsDouble(items[i]);
            if (out[i] == -1.0 && PyErr_Occurred())
                return false;
        }
    } else if (PyArray_Check(obj)) {
        PyArrayObject* a = reinterpret_cast<PyArrayObject*>(obj);
        if (PyArray_NDIM(a) != 1 || PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a)) {
            PyErr_Format(PyExc_TypeError, "%s must be a 1-D float64 array", what);
            return false;
        }
        if (PyArray_DIM(a, 0) != n) {
            PyErr_Format(PyExc_ValueError, "%s has %zd values, %zd needed", what, PyArray_DIM(a, 0), n);
            return false;
        }
        const char* p = PyArray_BYTES(a);
        for (Py_ssize_t i = 0; i < n; ++i, p += PyArray_STRIDE(a, 0))
            std::memcpy(out + i, p, sizeof(double));
    } else {
        Py_buffer view;
        if (PyObject_GetBuffer(obj, &view, PyBUF_STRIDED_RO | PyBUF_FORMAT) < 0)
            return false;
        bool ok = view.ndim == 1 && std::strcmp(view.format, "d") == 0;
        if (!ok)
            PyErr_Format(PyExc_TypeError, "%s must be a 1-D float64 array", what);
        else if (view.shape[0] != n) {
            PyErr_Format(PyExc_ValueError, "%s has %zd values, %zd needed", what, view.shape[0], n);
            ok = false;
        } else {
            const char* p = static_cast<const char*>(view.buf);
            for (Py_ssize_t i = 0; i < n; ++i, p += view.strides[0])
                std::memcpy(out + i, p, sizeof(double));
        }
        PyBuffer_Release(&view);
        if (!ok)
            return false;
    }
    for (Py_ssize_t i = 0; i < n; ++i)
        if (!std::isfinite(out[i])) {
            PyErr_Format(PyExc_ValueError, "%s[%zd] is not finite", what, i);
            return false;
        }
    return true;
}

bool read_args(Solvers* s, PyObject* const* args, Py_ssize_t nargs, Py_ssize_t needed, const char* name) {
    static const char* what[] = {"q", "qd", "qdd"};
    KDL::JntArray* targets[] = {&s->q, &s->qd, &s->qdd};
    if (nargs != needed) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd joint vectors, got %zd arguments", name, needed, nargs);
        return false;
    }
    for (Py_ssize_t k = 0; k < needed; ++k)
        if (!read_vector(args[k], targets[k]->data.data(), s->n, what[k]))
            return false;
    return true;
}

PyObject* new_array(int ndim, npy_intp* dims, const double* data) {
    PyObject* a = PyArray_SimpleNew(ndim, dims, NPY_DOUBLE);
    if (a) {
        npy_intp size = 1;
        for (int i = 0; i < ndim; ++i)
            size *= dims[i];
        std::memcpy(PyArray_DATA(reinterpret_cast<PyArrayObject*>(a)), data, size * sizeof(double));
    }
    return a;
}

PyObject* vector_out(const KDL::JntArray& v) {
    npy_intp dims[] = {static_cast<npy_intp>(v.rows())};
    return new_array(1, dims, v.data.data());
}

// Row-major copy of an Eigen (column-major) matrix, as PyKDL's M[i, j] reads it.
template <class Matrix>
PyObject* matrix_out(const Matrix& m) {
    npy_intp dims[] = {static_cast<npy_intp>(m.rows()), static_cast<npy_intp>(m.cols())};
    PyObject* a = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
    if (a)
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(a))), m.rows(), m.cols()) = m;
    return a;
}

void put_frame(const KDL::Frame& f, double* T) {
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
            T[4 * i + j] = f.M.data[3 * i + j];
        T[4 * i + 3] = f.p.data[i];
    }
    T[12] = T[13] = T[14] = 0.0;
    T[15] = 1.0;
}

PyObject* failed(int rc, const char* solver) {
    PyErr_Format(PyExc_RuntimeError, "KDL %s failed (error %d)", solver, rc);
    return nullptr;
}

PyObject* Model_fk(Model* self, PyObject* const* args, Py_ssize_t nargs) {
    Solvers* s = self->s;
    if (!read_args(s, args, nargs, 1, "fk"))
        return nullptr;
    KDL::Frame f;
    int rc = s->fk->JntToCart(s->q, f);
    if (rc < 0)
        return failed(rc, "FK");
    double T[16];
    put_frame(f, T);
    npy_intp dims[] = {4, 4};
    return new_array(2, dims, T);
}

PyObject* Model_segment_poses(Model* self, PyObject* const* args, Py_ssize_t nargs) {
    Solvers* s = self->s;
    if (!read_args(s, args, nargs, 1, "segment_poses"))
        return nullptr;
    std::vector<double> T(16 * s->n);
    for (unsigned k = 0; k < s->n; ++k) {
        KDL::Frame f;
        int rc = s->fk->JntToCart(s->q, f, k + 1);
        if (rc < 0)
            return failed(rc, "FK");
        put_frame(f, &T[16 * k]);
    }
    npy_intp dims[] = {static_cast<npy_intp>(s->n), 4, 4};
    return new_array(3, dims, T.data());
}

PyObject* Model_jacobian(Model* self, PyObject* const* args, Py_ssize_t nargs) {
    Solvers* s = self->s;
    if (!read_args(s, args, nargs, 1, "jacobian"))
        return nullptr;
    int rc = s->jac->JntToJac(s->q, s->J);
    return rc < 0 ? failed(rc, "Jacobian") : matrix_out(s->J.data);
}

PyObject* Model_rnea(Model* self, PyObject* const* args, Py_ssize_t nargs) {
    Solvers* s = self->s;
    if (nargs < 3 || nargs > 4) {
        PyErr_SetString(PyExc_TypeError, "rnea takes q, qd, qdd and an optional tip wrench");
        return nullptr;
    }
    if (!read_args(s, args, 3, 3, "rnea"))
        return nullptr;
    KDL::Wrenches& w = s->wrenches;
    std::fill(w.begin(), w.end(), KDL::Wrench::Zero());
    if (nargs == 4 && args[3] != Py_None) {
        // the environment's wrench on the tip, in base_link axes at the tip origin, as KDL wants
        // it: in the tip segment's frame
        double f[6];
        if (!read_vector(args[3], f, 6, "f_ext"))
            return nullptr;
        KDL::Frame tip;
        int rc = s->fk->JntToCart(s->q, tip);
        if (rc < 0)
            return failed(rc, "FK");
        KDL::Rotation R = tip.M.Inverse();
        w.back() = KDL::Wrench(R * KDL::Vector(f[0], f[1], f[2]), R * KDL::Vector(f[3], f[4], f[5]));
    }
    int rc = s->rne->CartToJnt(s->q, s->qd, s->qdd, w, s->tau);
    return rc < 0 ? failed(rc, "RNE") : vector_out(s->tau);
}

PyObject* Model_gravity(Model* self, PyObject* const* args, Py_ssize_t nargs) {
    Solvers* s = self->s;
    if (!read_args(s, args, nargs, 1, "gravity"))
        return nullptr;
    int rc = s->dyn->JntToGravity(s->q, s->tau);
    return rc < 0 ? failed(rc, "gravity") : vector_out(s->tau);
}

PyObject* Model_coriolis(Model* self, PyObject* const* args, Py_ssize_t nargs) {
    Solvers* s = self->s;
    if (!read_args(s, args, nargs, 2, "coriolis"))
        return nullptr;
    int rc = s->dyn->JntToCoriolis(s->q, s->qd, s->tau);
    return rc < 0 ? failed(rc, "Coriolis") : vector_out(s->tau);
}

PyObject* Model_mass_matrix(Model* self, PyObject* const* args, Py_ssize_t nargs) {
    Solvers* s = self->s;
    if (!read_args(s, args, nargs, 1, "mass_matrix"))
        return nullptr;
    int rc = s->dyn->JntToMass(s->q, s->M);
    return rc < 0 ? failed(rc, "mass matrix") : matrix_out(s->M.data);
}

// Model(segments, inertia_terms, gravity): the chain of kdl_chain.SegmentSpec rows, each segment's
// inertia the left-to-right sum of its terms (as build_chain sums them with PyKDL).
int Model_init(Model* self, PyObject* args, PyObject* kwds) {
    static const char* keywords[] = {"segments", "inertia_terms", "gravity", nullptr};
    PyObject *segments_obj, *terms_obj, *gravity_obj;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOO", const_cast<char**>(keywords), &segments_obj, &terms_obj,
                                     &gravity_obj))
        return -1;
    double g[3];
    if (!read_vector(gravity_obj, g, 3, "gravity"))
        return -1;
    Py_buffer seg_view, term_view;
    Py_ssize_t n_seg = table(segments_obj, &seg_view, SEGMENT_FIELDS, "segments");
    if (n_seg < 0)
        return -1;
    Py_ssize_t n_terms = table(terms_obj, &term_view, TERM_FIELDS, "inertia_terms");
    if (n_terms < 0) {
        PyBuffer_Release(&seg_view);
        return -1;
    }
    const double* rows = static_cast<const double*>(seg_view.buf);
    const double* terms = static_cast<const double*>(term_view.buf);
    std::vector<KDL::RigidBodyInertia> inertia(n_seg);
    const char* error = nullptr;
    for (Py_ssize_t t = 0; t < n_terms && !error; ++t) {
        const double* r = terms + t * TERM_FIELDS;
        Py_ssize_t k = static_cast<Py_ssize_t>(r[0]);
        if (r[0] != k || k < 0 || k >= n_seg)
            error = "an inertia term names no segment";
        else
            inertia[k] = inertia[k] + KDL::RigidBodyInertia(
                r[1], KDL::Vector(r[2], r[3], r[4]), KDL::RotationalInertia(r[5], r[6], r[7], r[8], r[9], r[10]));
    }
    auto s = std::make_unique<Solvers>();
    for (Py_ssize_t k = 0; k < n_seg && !error; ++k) {
        const double* r = rows + k * SEGMENT_FIELDS;
        KDL::Joint::JointType type = static_cast<KDL::Joint::JointType>(static_cast<int>(r[0]));
        KDL::Frame tip(KDL::Rotation(r[7], r[8], r[9], r[10], r[11], r[12], r[13], r[14], r[15]),
                       KDL::Vector(r[16], r[17], r[18]));
        if (type == KDL::Joint::Fixed)
            s->chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::Fixed), tip, inertia[k]));
        else if (type == KDL::Joint::RotAxis || type == KDL::Joint::TransAxis)
            s->chain.addSegment(KDL::Segment(
                KDL::Joint(KDL::Vector(r[1], r[2], r[3]), KDL::Vector(r[4], r[5], r[6]), type), tip, inertia[k]));
        else
            error = "a segment's joint type is not RotAxis, TransAxis or Fixed";
    }
    PyBuffer_Release(&seg_view);
    PyBuffer_Release(&term_view);
    if (error) {
        PyErr_SetString(PyExc_ValueError, error);
        return -1;
    }
    KDL::Vector gravity(g[0], g[1], g[2]);
    s->n = s->chain.getNrOfJoints();
    s->fk = std::make_unique<KDL::ChainFkSolverPos_recursive>(s->chain);
    s->jac = std::make_unique<KDL::ChainJntToJacSolver>(s->chain);
    s->rne = std::make_unique<KDL::ChainIdSolver_RNE>(s->chain, gravity);
    s->dyn = std::make_unique<KDL::ChainDynParam>(s->chain, gravity);
    for (KDL::JntArray* a : {&s->q, &s->qd, &s->qdd, &s->tau})
        a->resize(s->n);
    s->wrenches.assign(s->chain.getNrOfSegments(), KDL::Wrench::Zero());
    s->J.resize(s->n);
    s->M.resize(s->n);
    delete self->s;
    self->s = s.release();
    return 0;
}

void Model_dealloc(Model* self) {
    delete self->s;
    Py_TYPE(self)->tp_free(reinterpret_cast<PyObject*>(self));
}

// Every method needs a constructed model; tp_new leaves s null until __init__ succeeds.
template <PyObject* (*method)(Model*, PyObject* const*, Py_ssize_t)>
PyObject* guarded(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
    Model* m = reinterpret_cast<Model*>(self);
    if (!m->s) {
        PyErr_SetString(PyExc_RuntimeError, "Model was not initialised");
        return nullptr;
    }
    return method(m, args, nargs);
}

PyObject* Model_nr_of_joints(PyObject* self, void*) {
    Model* m = reinterpret_cast<Model*>(self);
    return PyLong_FromUnsignedLong(m->s ? m->s->n : 0);
}

#define METHOD(name, doc) \
    {#name, reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)()>(guarded<Model_##name>)), METH_FASTCALL, doc}

PyMethodDef Model_methods[] = {
    METHOD(fk, "fk(q) -> 4x4 pose of the chain's tip"),
    METHOD(segment_poses, "segment_poses(q) -> (n, 4, 4) poses after each actuated segment"),
    METHOD(jacobian, "jacobian(q) -> 6 x n geometric Jacobian at the tip"),
    METHOD(rnea, "rnea(q, qd, qdd[, f_ext]) -> joint torques (KDL RNE); f_ext in base axes at the tip"),
    METHOD(gravity, "gravity(q) -> gravity torques (ChainDynParam)"),
    METHOD(coriolis, "coriolis(q, qd) -> Coriolis and centrifugal torques (ChainDynParam)"),
    METHOD(mass_matrix, "mass_matrix(q) -> n x n joint-space inertia matrix (ChainDynParam)"),
    {nullptr, nullptr, 0, nullptr},
};

PyGetSetDef Model_getset[] = {
    {"n", Model_nr_of_joints, nullptr, "number of joints", nullptr},
    {nullptr, nullptr, nullptr, nullptr, nullptr},
};

PyTypeObject ModelType = {PyVarObject_HEAD_INIT(nullptr, 0)};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "modbot_kdl._kdl",
                      "KDL chain solvers for RobotModel, called with whole float64 arrays.", -1};

}  // namespace

PyMODINIT_FUNC PyInit__kdl() {
    import_array();
    ModelType.tp_name = "modbot_kdl._kdl.Model";
    ModelType.tp_doc = "Model(segments, inertia_terms, gravity): a KDL chain and its solvers";
    ModelType.tp_basicsize = sizeof(Model);
    ModelType.tp_flags = Py_TPFLAGS_DEFAULT;
    ModelType.tp_new = PyType_GenericNew;
    ModelType.tp_init = reinterpret_cast<initproc>(Model_init);
    ModelType.tp_dealloc = reinterpret_cast<destructor>(Model_dealloc);
    ModelType.tp_methods = Model_methods;
    ModelType.tp_getset = Model_getset;
    if (PyType_Ready(&ModelType) < 0)
        return nullptr;
    PyObject* m = PyModule_Create(&module);
    if (!m)
        return nullptr;
    Py_INCREF(&ModelType);
    if (PyModule_AddObject(m, "Model", reinterpret_cast<PyObject*>(&ModelType)) < 0) {
        Py_DECREF(&ModelType);
        Py_DECREF(m);
        return nullptr;
    }
    return m;
}
