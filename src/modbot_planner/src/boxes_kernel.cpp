// modbot_planner._boxes: the box bounds of boxes.py for many states, compiled (issue 19).
//
// Per state: forward kinematics of the URDF tree (one rotation per planned joint, fixed and held
// joints folded into the origins), every shape's pose, then the pairs in boxes.py's order —
// planes, self pairs, spheres, boxes — each first through its bounding-sphere test, then the
// separating-axis test of the outer boxes (a lower bound of the distance) and, when that is too
// close, of the inner boxes (an upper bound; for world boxes the nearest corner when the inner
// boxes are apart). A state is HIT as soon as one upper bound fails its threshold, UNKNOWN when
// some lower bound does, else FREE. The formulas and thresholds are boxes.py's (its docstring).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;

namespace {

using Vec = std::array<double, 3>;
using Mat = std::array<double, 9>;  // row major

enum : int8_t { FREE = 0, HIT = 1, UNKNOWN = 2 };

Mat mul(const Mat& a, const Mat& b) {
  Mat c;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      c[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
  return c;
}

Vec rotate(const Mat& a, const Vec& v) {
  return {a[0] * v[0] + a[1] * v[1] + a[2] * v[2], a[3] * v[0] + a[4] * v[1] + a[5] * v[2],
          a[6] * v[0] + a[7] * v[1] + a[8] * v[2]};
}

Vec rotate_t(const Mat& a, const Vec& v) {  // aᵀ v
  return {a[0] * v[0] + a[3] * v[1] + a[6] * v[2], a[1] * v[0] + a[4] * v[1] + a[7] * v[2],
          a[2] * v[0] + a[5] * v[1] + a[8] * v[2]};
}

Mat mul_t(const Mat& a, const Mat& b) {  // aᵀ b
  Mat c;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      c[3 * i + j] = a[i] * b[j] + a[3 + i] * b[3 + j] + a[6 + i] * b[6 + j];
  return c;
}

double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

Vec sub(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

// Largest separation of two oriented boxes over the 15 separating axes (boxes.separation).
double separation(const Vec& cA, const Mat& RA, const Vec& hA, const Vec& cB, const Mat& RB, const Vec& hB) {
  const Mat C = mul_t(RA, RB);
  Mat A;
  for (int k = 0; k < 9; ++k) A[k] = std::fabs(C[k]) + 1e-12;
  const Vec t = rotate_t(RA, sub(cB, cA));
  double best = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    const double s = std::fabs(t[i]) - hA[i] - (A[3 * i] * hB[0] + A[3 * i + 1] * hB[1] + A[3 * i + 2] * hB[2]);
    best = std::max(best, s);
  }
  for (int j = 0; j < 3; ++j) {
    const double s = std::fabs(t[0] * C[j] + t[1] * C[3 + j] + t[2] * C[6 + j]) -
                     (hA[0] * A[j] + hA[1] * A[3 + j] + hA[2] * A[6 + j]) - hB[j];
    best = std::max(best, s);
  }
  for (int i = 0; i < 3; ++i) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    for (int j = 0; j < 3; ++j) {
      const double c = C[3 * i + j];
      const double norm = std::sqrt(std::max(1.0 - c * c, 0.0));
      if (!(norm > 1e-6)) continue;
      const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double e = std::fabs(t[i2] * C[3 * i1 + j] - t[i1] * C[3 * i2 + j]) - hA[i1] * A[3 * i2 + j] -
                       hA[i2] * A[3 * i1 + j] - hB[j1] * A[3 * i + j2] - hB[j2] * A[3 * i + j1];
      best = std::max(best, e / norm);
    }
  }
  return best;
}

// Distance (0 inside) from point p to the box (c, R, h) (boxes.point_box).
double point_box(const Vec& p, const Vec& c, const Mat& R, const Vec& h) {
  const Vec local = rotate_t(R, sub(p, c));
  double s = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double d = std::max(std::fabs(local[k]) - h[k], 0.0);
    s += d * d;
  }
  return std::sqrt(s);
}

double nearest_corner(const Vec& cA, const Mat& RA, const Vec& hA, const Vec& cB, const Mat& RB, const Vec& hB) {
  double best = std::numeric_limits<double>::infinity();
  for (int x = -1; x <= 1; x += 2)
    for (int y = -1; y <= 1; y += 2)
      for (int z = -1; z <= 1; z += 2) {
        const Vec off = rotate(RA, Vec{x * hA[0], y * hA[1], z * hA[2]});
        best = std::min(best, point_box(Vec{cA[0] + off[0], cA[1] + off[1], cA[2] + off[2]}, cB, RB, hB));
      }
  return best;
}

// The nearest corner of either box to the other box: an upper bound of their distance.
double corner_distance(const Vec& cA, const Mat& RA, const Vec& hA, const Vec& cB, const Mat& RB, const Vec& hB) {
  return std::min(nearest_corner(cA, RA, hA, cB, RB, hB), nearest_corner(cB, RB, hB, cA, RA, hA));
}

template <typename T>
py::array_t<T, py::array::c_style | py::array::forcecast> need(py::handle obj, const char* what,
                                                               std::vector<py::ssize_t> shape) {
  auto a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a) throw std::invalid_argument(std::string(what) + ": not an array");
  if (a.ndim() != static_cast<py::ssize_t>(shape.size()))
    throw std::invalid_argument(std::string(what) + ": wrong number of dimensions");
  for (size_t k = 0; k < shape.size(); ++k)
    if (shape[k] >= 0 && a.shape(k) != shape[k]) throw std::invalid_argument(std::string(what) + ": wrong shape");
  return a;
}

Vec vec(const double* p) { return {p[0], p[1], p[2]}; }

Mat mat(const double* p) { return {p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]}; }

struct Body {
  int parent, column;
  Mat origin_R, K, K2;
  Vec origin_t;
};

struct Shape {
  int body;
  Mat R;
  Vec t, outer, inner;
  double rho, core;
};

struct Plane {
  Vec normal;
  double offset;
  std::vector<int> shapes;
};

struct Ball {
  Vec centre;
  double radius;
  std::vector<int> shapes;
};

struct WorldBox {
  Vec centre, outer, inner;
  Mat R;
  double reach;
  std::vector<int> shapes;
};

std::vector<int> kept(const py::array_t<uint8_t, py::array::c_style | py::array::forcecast>& keep, py::ssize_t row) {
  std::vector<int> out;
  for (py::ssize_t g = 0; g < keep.shape(1); ++g)
    if (keep.at(row, g)) out.push_back(static_cast<int>(g));
  return out;
}

class Kernel {
 public:
  Kernel(int n, py::handle parent, py::handle column, py::handle origin, py::handle axis, py::handle shape_body,
         py::handle shape_local, py::handle outer, py::handle inner, py::handle pairs, double tolerance,
         py::handle plane_normal, py::handle plane_offset, py::handle plane_keep, py::handle ball_centre,
         py::handle ball_radius, py::handle ball_keep, py::handle box_centre, py::handle box_rotation,
         py::handle box_outer, py::handle box_inner, py::handle box_keep, double padding)
      : n_(n), tol_(-tolerance), pad_(padding) {
    auto par = need<int64_t>(parent, "parent", {-1});
    const py::ssize_t B = par.shape(0);
    auto col = need<int64_t>(column, "column", {B});
    auto org = need<double>(origin, "origin", {B, 4, 4});
    auto ax = need<double>(axis, "axis", {B, 3});
    for (py::ssize_t b = 0; b < B; ++b) {
      Body body;
      body.parent = static_cast<int>(par.at(b));
      body.column = static_cast<int>(col.at(b));
      if (body.parent < 0 || body.parent > b || body.column < 0 || body.column >= n)
        throw std::invalid_argument("a body's parent must come before it and its column be in [0, n)");
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) body.origin_R[3 * i + j] = org.at(b, i, j);
        body.origin_t[i] = org.at(b, i, 3);
      }
      const double x = ax.at(b, 0), y = ax.at(b, 1), z = ax.at(b, 2);
      body.K = {0.0, -z, y, z, 0.0, -x, -y, x, 0.0};
      body.K2 = mul(body.K, body.K);
      bodies_.push_back(body);
    }
    auto sb = need<int64_t>(shape_body, "shape_body", {-1});
    const py::ssize_t G = sb.shape(0);
    auto loc = need<double>(shape_local, "shape_local", {G, 4, 4});
    auto out = need<double>(outer, "outer", {G, 3});
    auto inn = need<double>(inner, "inner", {G, 3});
    for (py::ssize_t g = 0; g < G; ++g) {
      Shape s;
      s.body = static_cast<int>(sb.at(g));
      if (s.body < 0 || s.body > B) throw std::invalid_argument("shape_body: no such body");
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) s.R[3 * i + j] = loc.at(g, i, j);
        s.t[i] = loc.at(g, i, 3);
        s.outer[i] = out.at(g, i);
        s.inner[i] = inn.at(g, i);
      }
      s.rho = std::sqrt(dot(s.outer, s.outer));
      s.core = std::min({s.inner[0], s.inner[1], s.inner[2]});
      shapes_.push_back(s);
    }
    auto pr = need<int64_t>(pairs, "pairs", {-1, 2});
    for (py::ssize_t k = 0; k < pr.shape(0); ++k) {
      const int a = static_cast<int>(pr.at(k, 0)), b = static_cast<int>(pr.at(k, 1));
      if (a < 0 || a >= G || b < 0 || b >= G) throw std::invalid_argument("pairs: no such shape");
      pairs_.push_back({a, b});
    }
    auto pn = need<double>(plane_normal, "plane_normal", {-1, 3});
    auto po = need<double>(plane_offset, "plane_offset", {pn.shape(0)});
    auto pk = need<uint8_t>(plane_keep, "plane_keep", {pn.shape(0), G});
    for (py::ssize_t k = 0; k < pn.shape(0); ++k)
      planes_.push_back({vec(pn.data(k, 0)), po.at(k), kept(pk, k)});
    auto bc = need<double>(ball_centre, "ball_centre", {-1, 3});
    auto br = need<double>(ball_radius, "ball_radius", {bc.shape(0)});
    auto bk = need<uint8_t>(ball_keep, "ball_keep", {bc.shape(0), G});
    for (py::ssize_t k = 0; k < bc.shape(0); ++k) balls_.push_back({vec(bc.data(k, 0)), br.at(k), kept(bk, k)});
    auto xc = need<double>(box_centre, "box_centre", {-1, 3});
    const py::ssize_t X = xc.shape(0);
    auto xr = need<double>(box_rotation, "box_rotation", {X, 3, 3});
    auto xo = need<double>(box_outer, "box_outer", {X, 3});
    auto xi = need<double>(box_inner, "box_inner", {X, 3});
    auto xk = need<uint8_t>(box_keep, "box_keep", {X, G});
    for (py::ssize_t k = 0; k < X; ++k) {
      WorldBox w{vec(xc.data(k, 0)), vec(xo.data(k, 0)), vec(xi.data(k, 0)), mat(xr.data(k, 0, 0)), 0.0, kept(xk, k)};
      w.reach = std::sqrt(dot(w.outer, w.outer));
      boxes_.push_back(w);
    }
  }

  // FREE / HIT / UNKNOWN per row of Q (N × n); with stop_at_hit the rows after the first HIT are left out;
  // margin: added to the padding of the world objects.
  py::array_t<int8_t> classify(py::handle Qobj, bool stop_at_hit, double margin) const {
    auto Q = need<double>(Qobj, "Q", {-1, n_});
    const py::ssize_t N = Q.shape(0);
    std::vector<int8_t> status;
    status.reserve(N);
    {
      py::gil_scoped_release release;
      std::vector<Mat> Rb(bodies_.size() + 1), Rg(shapes_.size());
      std::vector<Vec> pb(bodies_.size() + 1), cg(shapes_.size());
      for (py::ssize_t s = 0; s < N; ++s) {
        const int8_t v = state(Q.data(s, 0), pad_ + margin, Rb, pb, Rg, cg);
        status.push_back(v);
        if (stop_at_hit && v == HIT) break;
      }
    }
    py::array_t<int8_t> result(static_cast<py::ssize_t>(status.size()));
    std::copy(status.begin(), status.end(), result.mutable_data());
    return result;
  }

 private:
  int8_t state(const double* q, double pad, std::vector<Mat>& Rb, std::vector<Vec>& pb, std::vector<Mat>& Rg,
               std::vector<Vec>& cg) const {
    Rb[0] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    pb[0] = {0, 0, 0};
    for (size_t k = 0; k < bodies_.size(); ++k) {
      const Body& b = bodies_[k];
      const double s = std::sin(q[b.column]), c = 1.0 - std::cos(q[b.column]);
      Mat rot;
      for (int i = 0; i < 9; ++i) rot[i] = (i % 4 == 0 ? 1.0 : 0.0) + s * b.K[i] + c * b.K2[i];
      Rb[k + 1] = mul(Rb[b.parent], mul(b.origin_R, rot));
      const Vec o = rotate(Rb[b.parent], b.origin_t);
      pb[k + 1] = {pb[b.parent][0] + o[0], pb[b.parent][1] + o[1], pb[b.parent][2] + o[2]};
    }
    for (size_t g = 0; g < shapes_.size(); ++g) {
      const Shape& sh = shapes_[g];
      const Vec o = rotate(Rb[sh.body], sh.t);
      cg[g] = {pb[sh.body][0] + o[0], pb[sh.body][1] + o[1], pb[sh.body][2] + o[2]};
      Rg[g] = mul(Rb[sh.body], sh.R);
    }
    bool unknown = false;
    for (const Plane& p : planes_) {  // exact: a box's lowest corner
      for (int g : p.shapes) {
        const Shape& sh = shapes_[g];
        const Vec reach = rotate_t(Rg[g], p.normal);
        const double height = dot(cg[g], p.normal) - p.offset;
        double in = 0.0, out = 0.0;
        for (int k = 0; k < 3; ++k) {
          in += std::fabs(reach[k]) * sh.inner[k];
          out += std::fabs(reach[k]) * sh.outer[k];
        }
        if (height - in < pad) return HIT;
        if (height - out < pad) unknown = true;
      }
    }
    for (const auto& pr : pairs_) {
      const Shape &A = shapes_[pr[0]], &B = shapes_[pr[1]];
      const Vec D = sub(cg[pr[0]], cg[pr[1]]);
      const double d2 = dot(D, D);
      const double core = std::max(A.core + B.core + tol_, 0.0);
      if (d2 < core * core) return HIT;
      const double reach = A.rho + B.rho + tol_;
      if (!(d2 < reach * reach)) continue;
      if (separation(cg[pr[0]], Rg[pr[0]], A.outer, cg[pr[1]], Rg[pr[1]], B.outer) < tol_) {
        if (separation(cg[pr[0]], Rg[pr[0]], A.inner, cg[pr[1]], Rg[pr[1]], B.inner) < tol_) return HIT;
        unknown = true;
      }
    }
    for (const Ball& w : balls_) {
      for (int g : w.shapes) {
        const Shape& sh = shapes_[g];
        const Vec D = sub(cg[g], w.centre);
        if (!(std::sqrt(dot(D, D)) < sh.rho + w.radius + pad)) continue;
        if (point_box(w.centre, cg[g], Rg[g], sh.inner) - w.radius < pad) return HIT;
        if (point_box(w.centre, cg[g], Rg[g], sh.outer) - w.radius < pad) unknown = true;
      }
    }
    for (const WorldBox& w : boxes_) {
      for (int g : w.shapes) {
        const Shape& sh = shapes_[g];
        const Vec D = sub(cg[g], w.centre);
        const double reach = sh.rho + w.reach + pad;
        if (!(dot(D, D) < reach * reach)) continue;
        if (!(separation(cg[g], Rg[g], sh.outer, w.centre, w.R, w.outer) < pad)) continue;
        double upper = separation(cg[g], Rg[g], sh.inner, w.centre, w.R, w.inner);
        if (upper >= 0) upper = corner_distance(cg[g], Rg[g], sh.inner, w.centre, w.R, w.inner);
        if (upper < pad) return HIT;
        unknown = true;
      }
    }
    return unknown ? UNKNOWN : FREE;
  }

  int n_;
  double tol_, pad_;
  std::vector<Body> bodies_;
  std::vector<Shape> shapes_;
  std::vector<std::array<int, 2>> pairs_;
  std::vector<Plane> planes_;
  std::vector<Ball> balls_;
  std::vector<WorldBox> boxes_;
};

}  // namespace

PYBIND11_MODULE(_boxes, m) {
  m.doc() = "The box bounds of modbot_planner.boxes for many states at once (FREE 0, HIT 1, UNKNOWN 2).";
  py::class_<Kernel>(m, "Kernel")
      .def(py::init<int, py::handle, py::handle, py::handle, py::handle, py::handle, py::handle, py::handle,
                    py::handle, py::handle, double, py::handle, py::handle, py::handle, py::handle, py::handle,
                    py::handle, py::handle, py::handle, py::handle, py::handle, py::handle, double>())
      .def("classify", &Kernel::classify, py::arg("Q"), py::arg("stop_at_hit") = false, py::arg("margin") = 0.0,
           "FREE / HIT / UNKNOWN (int8) per row of Q; stop_at_hit: end after the first HIT row; "
           "margin (m): added to the world objects' padding.");
}
