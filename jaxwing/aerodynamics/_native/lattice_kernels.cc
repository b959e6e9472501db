// Biot-Savart kernels of the vortex lattice as XLA FFI custom calls (CPU).
//
// The same regularised formulas as jaxwing/aerodynamics/vlm_kernels.py (the wash
// w . v in Lagrange form as `segment_dot` / `semi_infinite_dot`, the velocity in the
// direct form of `segment` / `semi_infinite`), evaluated for every point against every
// filament of one surface in one pass, and, in the "coefficient" handlers, with the
// derivatives of each pair reduced on the spot:
//   * per point: sum_f s_f d(.)/dX (the point moves), sum_f s_f d(.)/dW (wash only),
//     sum_l s_l d(.)/dd (the wake direction);
//   * per point and lattice node: sum over the filaments ending at the node.
// These are the coefficients of the tangent, which jaxwing/aerodynamics/native.py
// contracts with the input tangents in plain JAX (so that JAX transposes matrix
// products, not the kernel). Why: XLA's reverse pass over the point x filament pairs
// costs 10-15x its fused forward kernel on a CPU; one hand-written pass costs ~4x.
//
// Inputs: points X (C,3), directions W (C,3) (wash), lattice nodes E (K,3), unit wake
// direction d (3), filament strengths s (Fs) (segments ia -> ib, node indices) and
// sl (Fl) (semi-infinite wake legs from node il along d), own (C) (velocity: the
// segment each point skips, -1 for none), rc2 (0-d: the core radius squared). Attribute:
// sym (1: add the mirror image y -> -y of the point, as in vlm._field).
// All arrays are row-major float64 / int32.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <thread>
#include <vector>

#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

namespace {

constexpr double kFourPi = 12.566370614359172;
constexpr double kTiny2 = 1e-24;  // _TINY**2
constexpr double kTiny4 = 1e-48;  // _TINY**4

struct Lattice {
  int64_t K, Fs, Fl;
  std::vector<double> ax, ay, az, bx, by, bz, lx, ly, lz;  // gathered end points
  const int32_t *ia, *ib, *il;
  double dx, dy, dz;
};

Lattice gather(ffi::Buffer<ffi::F64> &E, ffi::Buffer<ffi::F64> &d, ffi::Buffer<ffi::S32> &ia,
               ffi::Buffer<ffi::S32> &ib, ffi::Buffer<ffi::S32> &il) {
  Lattice L;
  L.K = E.dimensions()[0];
  L.Fs = ia.element_count();
  L.Fl = il.element_count();
  const double *e = E.typed_data();
  L.ia = ia.typed_data();
  L.ib = ib.typed_data();
  L.il = il.typed_data();
  L.ax.resize(L.Fs); L.ay.resize(L.Fs); L.az.resize(L.Fs);
  L.bx.resize(L.Fs); L.by.resize(L.Fs); L.bz.resize(L.Fs);
  L.lx.resize(L.Fl); L.ly.resize(L.Fl); L.lz.resize(L.Fl);
  for (int64_t f = 0; f < L.Fs; f++) {
    L.ax[f] = e[3 * L.ia[f]]; L.ay[f] = e[3 * L.ia[f] + 1]; L.az[f] = e[3 * L.ia[f] + 2];
    L.bx[f] = e[3 * L.ib[f]]; L.by[f] = e[3 * L.ib[f] + 1]; L.bz[f] = e[3 * L.ib[f] + 2];
  }
  for (int64_t f = 0; f < L.Fl; f++) {
    L.lx[f] = e[3 * L.il[f]]; L.ly[f] = e[3 * L.il[f] + 1]; L.lz[f] = e[3 * L.il[f] + 2];
  }
  const double *dd = d.typed_data();
  L.dx = dd[0]; L.dy = dd[1]; L.dz = dd[2];
  return L;
}

// Rows [0, C) split over the machine's threads (rows are independent).
template <class F>
void parallel_rows(int64_t C, int64_t work_per_row, F &&fn) {
  int64_t n = std::max<int64_t>(1, std::min<int64_t>(std::thread::hardware_concurrency(), 64));
  if (C * work_per_row < (1 << 16)) n = 1;  // small: not worth a thread
  n = std::min(n, C);
  if (n <= 1) { fn(0, C); return; }
  std::vector<std::thread> pool;
  int64_t step = (C + n - 1) / n;
  for (int64_t t = 1; t < n; t++) {
    int64_t lo = t * step, hi = std::min(C, lo + step);
    if (lo < hi) pool.emplace_back([&fn, lo, hi] { fn(lo, hi); });
  }
  fn(0, std::min(C, step));
  for (auto &th : pool) th.join();
}

// ---------------------------------------------------------------- wash (w . v)

// One evaluation point p with direction w against all filaments: adds the per-filament
// wash to phi (Fs) and psi (Fl); with coef, the strength-weighted derivatives w.r.t.
// the two segment ends (g1: d/dr1, g2: d/dr2, per filament, times s) into g1, g2
// (3 x Fs, overwritten), w.r.t. the leg origin into gl (3 x Fl, overwritten), and the
// row sums (d/dp, d/dw, d/dd) into sums[9].
void wash_point(const Lattice &L, const double *p, const double *w, double rc2, const double *s,
                const double *sl, double *phi, double *psi, bool coef, double *g1, double *g2,
                double *gl, double *sums) {
  const double px = p[0], py = p[1], pz = p[2], wx = w[0], wy = w[1], wz = w[2];
  const int64_t Fs = L.Fs, Fl = L.Fl;
  const double *ax = L.ax.data(), *ay = L.ay.data(), *az = L.az.data();
  const double *bx = L.bx.data(), *by = L.by.data(), *bz = L.bz.data();
  double sp0 = 0, sp1 = 0, sp2 = 0, sw0 = 0, sw1 = 0, sw2 = 0, sd0 = 0, sd1 = 0, sd2 = 0;
  if (!coef) {
#pragma omp simd
    for (int64_t f = 0; f < Fs; f++) {
      double r1x = px - ax[f], r1y = py - ay[f], r1z = pz - az[f];
      double r2x = px - bx[f], r2y = py - by[f], r2z = pz - bz[f];
      double s11 = r1x * r1x + r1y * r1y + r1z * r1z, s22 = r2x * r2x + r2y * r2y + r2z * r2z;
      double s12 = r1x * r2x + r1y * r2y + r1z * r2z;
      double n1 = std::sqrt(s11 + kTiny2), n2 = std::sqrt(s22 + kTiny2);
      double P = (s11 - s12) * n2 - (s12 - s22) * n1;
      double H = s11 * s22 - s12 * s12 + rc2 * (s11 + s22 - 2.0 * s12) + kTiny4;
      double trip = wx * (r1y * r2z - r1z * r2y) + wy * (r1z * r2x - r1x * r2z) + wz * (r1x * r2y - r1y * r2x);
      phi[f] += trip * P / (kFourPi * n1 * n2 * H);
    }
  } else {
#pragma omp simd reduction(+ : sp0, sp1, sp2, sw0, sw1, sw2)
    for (int64_t f = 0; f < Fs; f++) {
      double r1x = px - ax[f], r1y = py - ay[f], r1z = pz - az[f];
      double r2x = px - bx[f], r2y = py - by[f], r2z = pz - bz[f];
      double s11 = r1x * r1x + r1y * r1y + r1z * r1z, s22 = r2x * r2x + r2y * r2y + r2z * r2z;
      double s12 = r1x * r2x + r1y * r2y + r1z * r2z;
      double n1 = std::sqrt(s11 + kTiny2), n2 = std::sqrt(s22 + kTiny2);
      double i1 = 1.0 / n1, i2 = 1.0 / n2;
      double P = (s11 - s12) * n2 - (s12 - s22) * n1;
      double H = s11 * s22 - s12 * s12 + rc2 * (s11 + s22 - 2.0 * s12) + kTiny4;
      double iH = 1.0 / H;
      double cx = r1y * r2z - r1z * r2y, cy = r1z * r2x - r1x * r2z, cz = r1x * r2y - r1y * r2x;
      double trip = wx * cx + wy * cy + wz * cz;
      double iD = i1 * i2 * iH / kFourPi;
      double Q = P * iD;
      phi[f] += trip * Q;
      // dQ/ds = (dP/ds - Q dD/ds) / D, with dD/ds / D below
      double Q11 = (n2 - 0.5 * (s12 - s22) * i1) * iD - Q * (0.5 * i1 * i1 + (s22 + rc2) * iH);
      double Q22 = (0.5 * (s11 - s12) * i2 + n1) * iD - Q * (0.5 * i2 * i2 + (s11 + rc2) * iH);
      double Q12 = (-n2 - n1) * iD - Q * (-2.0 * (s12 + rc2) * iH);
      double sf = s[f], ts = trip * sf, qs = Q * sf;
      // d trip / d r1 = r2 x w, d trip / d r2 = w x r1
      double g1x = ts * (2 * Q11 * r1x + Q12 * r2x) + qs * (r2y * wz - r2z * wy);
      double g1y = ts * (2 * Q11 * r1y + Q12 * r2y) + qs * (r2z * wx - r2x * wz);
      double g1z = ts * (2 * Q11 * r1z + Q12 * r2z) + qs * (r2x * wy - r2y * wx);
      double g2x = ts * (2 * Q22 * r2x + Q12 * r1x) + qs * (wy * r1z - wz * r1y);
      double g2y = ts * (2 * Q22 * r2y + Q12 * r1y) + qs * (wz * r1x - wx * r1z);
      double g2z = ts * (2 * Q22 * r2z + Q12 * r1z) + qs * (wx * r1y - wy * r1x);
      sp0 += g1x + g2x; sp1 += g1y + g2y; sp2 += g1z + g2z;
      sw0 += qs * cx; sw1 += qs * cy; sw2 += qs * cz;
      g1[f] = g1x; g1[Fs + f] = g1y; g1[2 * Fs + f] = g1z;
      g2[f] = g2x; g2[Fs + f] = g2y; g2[2 * Fs + f] = g2z;
    }
  }
  const double dx = L.dx, dy = L.dy, dz = L.dz;
  const double *lx = L.lx.data(), *ly = L.ly.data(), *lz = L.lz.data();
  if (!coef) {
#pragma omp simd
    for (int64_t f = 0; f < Fl; f++) {
      double rx = px - lx[f], ry = py - ly[f], rz = pz - lz[f];
      double s11 = rx * rx + ry * ry + rz * rz, c = dx * rx + dy * ry + dz * rz;
      double n1 = std::sqrt(s11 + kTiny2);
      double trip = wx * (dy * rz - dz * ry) + wy * (dz * rx - dx * rz) + wz * (dx * ry - dy * rx);
      psi[f] += trip * (n1 + c) / (kFourPi * n1 * (s11 - c * c + rc2 + kTiny4));
    }
  } else {
#pragma omp simd reduction(+ : sp0, sp1, sp2, sw0, sw1, sw2, sd0, sd1, sd2)
    for (int64_t f = 0; f < Fl; f++) {
      double rx = px - lx[f], ry = py - ly[f], rz = pz - lz[f];
      double s11 = rx * rx + ry * ry + rz * rz, c = dx * rx + dy * ry + dz * rz;
      double n1 = std::sqrt(s11 + kTiny2), i1 = 1.0 / n1;
      double iG = 1.0 / (kFourPi * (s11 - c * c + rc2 + kTiny4));
      double cx = dy * rz - dz * ry, cy = dz * rx - dx * rz, cz = dx * ry - dy * rx;
      double trip = wx * cx + wy * cy + wz * cz;
      double T = (1.0 + c * i1) * iG;  // (n1 + c) / (4 pi n1 G)
      psi[f] += trip * T;
      double G4 = kFourPi * iG;  // 1 / G
      double Ts = -0.5 * c * i1 * i1 * i1 * iG - T * G4;  // dT/ds11
      double Tc = i1 * iG + 2.0 * c * T * G4;             // dT/dc
      double sf = sl[f], ts = trip * sf, qs = T * sf;
      // d trip / d r = w x d, d trip / d d = r x w; dT/dr = 2 Ts r + Tc d, dT/dd = Tc r
      double grx = ts * (2 * Ts * rx + Tc * dx) + qs * (wy * dz - wz * dy);
      double gry = ts * (2 * Ts * ry + Tc * dy) + qs * (wz * dx - wx * dz);
      double grz = ts * (2 * Ts * rz + Tc * dz) + qs * (wx * dy - wy * dx);
      sp0 += grx; sp1 += gry; sp2 += grz;
      sw0 += qs * cx; sw1 += qs * cy; sw2 += qs * cz;
      sd0 += ts * Tc * rx + qs * (ry * wz - rz * wy);
      sd1 += ts * Tc * ry + qs * (rz * wx - rx * wz);
      sd2 += ts * Tc * rz + qs * (rx * wy - ry * wx);
      gl[f] = grx; gl[Fl + f] = gry; gl[2 * Fl + f] = grz;
    }
    sums[0] = sp0; sums[1] = sp1; sums[2] = sp2;
    sums[3] = sw0; sums[4] = sw1; sums[5] = sw2;
    sums[6] = sd0; sums[7] = sd1; sums[8] = sd2;
  }
}

// me (K,3) -= per-filament end derivatives: the ends move with their nodes (r1 = X - a).
void scatter_nodes(const Lattice &L, const double *g1, const double *g2, const double *gl, double *me) {
  const int64_t Fs = L.Fs, Fl = L.Fl;
  for (int64_t f = 0; f < Fs; f++) {
    double *a = me + 3 * L.ia[f], *b = me + 3 * L.ib[f];
    a[0] -= g1[f]; a[1] -= g1[Fs + f]; a[2] -= g1[2 * Fs + f];
    b[0] -= g2[f]; b[1] -= g2[Fs + f]; b[2] -= g2[2 * Fs + f];
  }
  for (int64_t f = 0; f < Fl; f++) {
    double *l = me + 3 * L.il[f];
    l[0] -= gl[f]; l[1] -= gl[Fl + f]; l[2] -= gl[2 * Fl + f];
  }
}

constexpr double kMirror[3] = {1.0, -1.0, 1.0};

ffi::Error WashImpl(bool coef, ffi::Buffer<ffi::F64> X, ffi::Buffer<ffi::F64> W, ffi::Buffer<ffi::F64> E,
                    ffi::Buffer<ffi::F64> d, ffi::Buffer<ffi::F64> s, ffi::Buffer<ffi::F64> sl,
                    ffi::Buffer<ffi::S32> ia, ffi::Buffer<ffi::S32> ib, ffi::Buffer<ffi::S32> il, double rc2,
                    int64_t sym, double *phi, double *psi, double *rx, double *rw, double *gd, double *me) {
  Lattice L = gather(E, d, ia, ib, il);
  const int64_t C = X.dimensions()[0], Fs = L.Fs, Fl = L.Fl, K = L.K;
  if (s.element_count() != Fs || sl.element_count() != Fl || W.dimensions()[0] != C)
    return ffi::Error(ffi::ErrorCode::kInvalidArgument, "jaxwing lattice wash: inconsistent shapes");
  const double *x = X.typed_data(), *w = W.typed_data(), *ps = s.typed_data(), *psl = sl.typed_data();
  parallel_rows(C, Fs + Fl, [&](int64_t lo, int64_t hi) {
    std::vector<double> g1, g2, gl;
    if (coef) { g1.resize(3 * Fs); g2.resize(3 * Fs); gl.resize(3 * Fl); }
    for (int64_t i = lo; i < hi; i++) {
      double *phi_i = phi + i * Fs, *psi_i = psi + i * Fl;
      std::fill(phi_i, phi_i + Fs, 0.0);
      std::fill(psi_i, psi_i + Fl, 0.0);
      double *me_i = coef ? me + i * K * 3 : nullptr;
      if (coef) std::fill(me_i, me_i + 3 * K, 0.0);
      double acc[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
      for (int m = 0; m < (sym ? 2 : 1); m++) {
        double p[3], ww[3], sums[9];
        for (int k = 0; k < 3; k++) {
          double r = m ? kMirror[k] : 1.0;
          p[k] = r * x[3 * i + k];
          ww[k] = r * w[3 * i + k];
        }
        wash_point(L, p, ww, rc2, ps, psl, phi_i, psi_i, coef, g1.data(), g2.data(), gl.data(), sums);
        if (coef) {
          // the image point R p, R w: d/dp = R d/d(Rp), d/dw = R d/d(Rw); nodes and d as they are
          for (int k = 0; k < 3; k++) {
            double r = m ? kMirror[k] : 1.0;
            acc[k] += r * sums[k];
            acc[3 + k] += r * sums[3 + k];
            acc[6 + k] += sums[6 + k];
          }
          scatter_nodes(L, g1.data(), g2.data(), gl.data(), me_i);
        }
      }
      if (coef)
        for (int k = 0; k < 3; k++) {
          rx[3 * i + k] = acc[k];
          rw[3 * i + k] = acc[3 + k];
          gd[3 * i + k] = acc[6 + k];
        }
    }
  });
  return ffi::Error::Success();
}

ffi::Error WashValue(ffi::Buffer<ffi::F64> X, ffi::Buffer<ffi::F64> W, ffi::Buffer<ffi::F64> E,
                     ffi::Buffer<ffi::F64> d, ffi::Buffer<ffi::F64> s, ffi::Buffer<ffi::F64> sl,
                     ffi::Buffer<ffi::S32> ia, ffi::Buffer<ffi::S32> ib, ffi::Buffer<ffi::S32> il, ffi::Buffer<ffi::F64> rc2b,
                     int64_t sym, ffi::ResultBuffer<ffi::F64> phi, ffi::ResultBuffer<ffi::F64> psi) {
  return WashImpl(false, X, W, E, d, s, sl, ia, ib, il, rc2b.typed_data()[0], sym, phi->typed_data(), psi->typed_data(), nullptr,
                  nullptr, nullptr, nullptr);
}

ffi::Error WashCoef(ffi::Buffer<ffi::F64> X, ffi::Buffer<ffi::F64> W, ffi::Buffer<ffi::F64> E,
                    ffi::Buffer<ffi::F64> d, ffi::Buffer<ffi::F64> s, ffi::Buffer<ffi::F64> sl,
                    ffi::Buffer<ffi::S32> ia, ffi::Buffer<ffi::S32> ib, ffi::Buffer<ffi::S32> il, ffi::Buffer<ffi::F64> rc2b,
                    int64_t sym, ffi::ResultBuffer<ffi::F64> phi, ffi::ResultBuffer<ffi::F64> psi,
                    ffi::ResultBuffer<ffi::F64> rx, ffi::ResultBuffer<ffi::F64> rw, ffi::ResultBuffer<ffi::F64> gd,
                    ffi::ResultBuffer<ffi::F64> me) {
  return WashImpl(true, X, W, E, d, s, sl, ia, ib, il, rc2b.typed_data()[0], sym, phi->typed_data(), psi->typed_data(),
                  rx->typed_data(), rw->typed_data(), gd->typed_data(), me->typed_data());
}


// ------------------------------------------------------------ velocity (3 components)

// Value only: adds sgn[k] * sum_f s_f v_f,k(p) (skipping segment `own`) to val.
void velocity_value_point(const Lattice &L, const double *p, int64_t own, double rc2, const double *s,
                          const double *sl, const double *sgn, double *val) {
  const double px = p[0], py = p[1], pz = p[2];
  const int64_t Fs = L.Fs, Fl = L.Fl;
  const double *ax = L.ax.data(), *ay = L.ay.data(), *az = L.az.data();
  const double *bx = L.bx.data(), *by = L.by.data(), *bz = L.bz.data();
  double v0 = 0, v1 = 0, v2 = 0;
#pragma omp simd reduction(+ : v0, v1, v2)
  for (int64_t f = 0; f < Fs; f++) {
    double r1x = px - ax[f], r1y = py - ay[f], r1z = pz - az[f];
    double r2x = px - bx[f], r2y = py - by[f], r2z = pz - bz[f];
    double r0x = r1x - r2x, r0y = r1y - r2y, r0z = r1z - r2z;
    double cx = r1y * r2z - r1z * r2y, cy = r1z * r2x - r1x * r2z, cz = r1x * r2y - r1y * r2x;
    double cross2 = cx * cx + cy * cy + cz * cz, r0sq = r0x * r0x + r0y * r0y + r0z * r0z;
    double i1 = 1.0 / std::sqrt(r1x * r1x + r1y * r1y + r1z * r1z + kTiny2);
    double i2 = 1.0 / std::sqrt(r2x * r2x + r2y * r2y + r2z * r2z + kTiny2);
    double proj = r0x * (r1x * i1 - r2x * i2) + r0y * (r1y * i1 - r2y * i2) + r0z * (r1z * i1 - r2z * i2);
    double co = (f == own ? 0.0 : s[f]) * proj / (kFourPi * (cross2 + rc2 * r0sq + kTiny4));
    v0 += cx * co; v1 += cy * co; v2 += cz * co;
  }
  const double dx = L.dx, dy = L.dy, dz = L.dz;
  const double *lx = L.lx.data(), *ly = L.ly.data(), *lz = L.lz.data();
#pragma omp simd reduction(+ : v0, v1, v2)
  for (int64_t f = 0; f < Fl; f++) {
    double rx = px - lx[f], ry = py - ly[f], rz = pz - lz[f];
    double cx = dy * rz - dz * ry, cy = dz * rx - dx * rz, cz = dx * ry - dy * rx;
    double cross2 = cx * cx + cy * cy + cz * cz;
    double n1 = std::sqrt(rx * rx + ry * ry + rz * rz + kTiny2);
    double co = sl[f] * (1.0 + (dx * rx + dy * ry + dz * rz) / n1) / (kFourPi * (cross2 + rc2 + kTiny4));
    v0 += cx * co; v1 += cy * co; v2 += cz * co;
  }
  val[0] += sgn[0] * v0; val[1] += sgn[1] * v1; val[2] += sgn[2] * v2;
}

// With coefficients: adds the strength-weighted velocity to val (3) and, scaled by
// sgn[k] (the mirror image's R v), the unit velocities to V (3 rows of stride CF) and
// Vl (stride CFl); writes the strength-weighted Jacobians d v_k / d r_j per filament,
// j1, j2 (9 x Fs: d/dr1, d/dr2, [3k+j][f]) and jl (9 x Fl), and their row sums into
// sums: [0:9] d/dp, [9:18] d/dd.
void velocity_coef_point(const Lattice &L, const double *p, int64_t own, double rc2, const double *s,
                         const double *sl, const double *sgn, double *val, double *V, int64_t CF, double *Vl,
                         int64_t CFl, double *j1, double *j2, double *jl, double *sums) {
  const double px = p[0], py = p[1], pz = p[2];
  const int64_t Fs = L.Fs, Fl = L.Fl;
  const double *ax = L.ax.data(), *ay = L.ay.data(), *az = L.az.data();
  const double *bx = L.bx.data(), *by = L.by.data(), *bz = L.bz.data();
  const double s0 = sgn[0], s1 = sgn[1], s2 = sgn[2];
  double v0 = 0, v1 = 0, v2 = 0;
  double J0 = 0, J1 = 0, J2 = 0, J3 = 0, J4 = 0, J5 = 0, J6 = 0, J7 = 0, J8 = 0;
#pragma omp simd reduction(+ : v0, v1, v2, J0, J1, J2, J3, J4, J5, J6, J7, J8)
  for (int64_t f = 0; f < Fs; f++) {
    double r1x = px - ax[f], r1y = py - ay[f], r1z = pz - az[f];
    double r2x = px - bx[f], r2y = py - by[f], r2z = pz - bz[f];
    double r0x = r1x - r2x, r0y = r1y - r2y, r0z = r1z - r2z;
    double cx = r1y * r2z - r1z * r2y, cy = r1z * r2x - r1x * r2z, cz = r1x * r2y - r1y * r2x;
    double cross2 = cx * cx + cy * cy + cz * cz, r0sq = r0x * r0x + r0y * r0y + r0z * r0z;
    double i1 = 1.0 / std::sqrt(r1x * r1x + r1y * r1y + r1z * r1z + kTiny2);
    double i2 = 1.0 / std::sqrt(r2x * r2x + r2y * r2y + r2z * r2z + kTiny2);
    double u1x = r1x * i1, u1y = r1y * i1, u1z = r1z * i1, u2x = r2x * i2, u2y = r2y * i2, u2z = r2z * i2;
    double proj = r0x * (u1x - u2x) + r0y * (u1y - u2y) + r0z * (u1z - u2z);
    double iK = 1.0 / (kFourPi * (cross2 + rc2 * r0sq + kTiny4));
    double co = proj * iK;
    double m = (f == own) ? 0.0 : 1.0;
    double sf = s[f] * m;
    double wx = cx * co * m, wy = cy * co * m, wz = cz * co * m;
    V[f] += s0 * wx; V[CF + f] += s1 * wy; V[2 * CF + f] += s2 * wz;
    v0 += s[f] * wx; v1 += s[f] * wy; v2 += s[f] * wz;
    double d1 = u1x * r0x + u1y * r0y + u1z * r0z, d2 = u2x * r0x + u2y * r0y + u2z * r0z;
    // grad coeff = (grad proj - coeff grad K) / K, K = 4 pi (cross2 + rc2 r0sq);
    // d cross2 / d r1 = 2 r2 x c, d cross2 / d r2 = 2 c x r1, d r0sq / d r1 = 2 r0 = -d r0sq / d r2
    double k8 = 2.0 * kFourPi * co;
    double g1x = ((u1x - u2x) + (r0x - u1x * d1) * i1 - k8 * ((r2y * cz - r2z * cy) + rc2 * r0x)) * iK;
    double g1y = ((u1y - u2y) + (r0y - u1y * d1) * i1 - k8 * ((r2z * cx - r2x * cz) + rc2 * r0y)) * iK;
    double g1z = ((u1z - u2z) + (r0z - u1z * d1) * i1 - k8 * ((r2x * cy - r2y * cx) + rc2 * r0z)) * iK;
    double g2x = (-(u1x - u2x) - (r0x - u2x * d2) * i2 - k8 * ((cy * r1z - cz * r1y) - rc2 * r0x)) * iK;
    double g2y = (-(u1y - u2y) - (r0y - u2y * d2) * i2 - k8 * ((cz * r1x - cx * r1z) - rc2 * r0y)) * iK;
    double g2z = (-(u1z - u2z) - (r0z - u2z * d2) * i2 - k8 * ((cx * r1y - cy * r1x) - rc2 * r0z)) * iK;
    double q = co * sf, ccx = cx * sf, ccy = cy * sf, ccz = cz * sf;
    // d c / d r1: rows (0, r2z, -r2y), (-r2z, 0, r2x), (r2y, -r2x, 0)
    double a00 = ccx * g1x, a01 = q * r2z + ccx * g1y, a02 = -q * r2y + ccx * g1z;
    double a10 = -q * r2z + ccy * g1x, a11 = ccy * g1y, a12 = q * r2x + ccy * g1z;
    double a20 = q * r2y + ccz * g1x, a21 = -q * r2x + ccz * g1y, a22 = ccz * g1z;
    // d c / d r2: rows (0, -r1z, r1y), (r1z, 0, -r1x), (-r1y, r1x, 0)
    double b00 = ccx * g2x, b01 = -q * r1z + ccx * g2y, b02 = q * r1y + ccx * g2z;
    double b10 = q * r1z + ccy * g2x, b11 = ccy * g2y, b12 = -q * r1x + ccy * g2z;
    double b20 = -q * r1y + ccz * g2x, b21 = q * r1x + ccz * g2y, b22 = ccz * g2z;
    j1[f] = a00; j1[Fs + f] = a01; j1[2 * Fs + f] = a02; j1[3 * Fs + f] = a10; j1[4 * Fs + f] = a11;
    j1[5 * Fs + f] = a12; j1[6 * Fs + f] = a20; j1[7 * Fs + f] = a21; j1[8 * Fs + f] = a22;
    j2[f] = b00; j2[Fs + f] = b01; j2[2 * Fs + f] = b02; j2[3 * Fs + f] = b10; j2[4 * Fs + f] = b11;
    j2[5 * Fs + f] = b12; j2[6 * Fs + f] = b20; j2[7 * Fs + f] = b21; j2[8 * Fs + f] = b22;
    J0 += a00 + b00; J1 += a01 + b01; J2 += a02 + b02; J3 += a10 + b10; J4 += a11 + b11;
    J5 += a12 + b12; J6 += a20 + b20; J7 += a21 + b21; J8 += a22 + b22;
  }
  const double dx = L.dx, dy = L.dy, dz = L.dz;
  const double *lx = L.lx.data(), *ly = L.ly.data(), *lz = L.lz.data();
  double P0 = 0, P1 = 0, P2 = 0, P3 = 0, P4 = 0, P5 = 0, P6 = 0, P7 = 0, P8 = 0;
  double D0 = 0, D1 = 0, D2 = 0, D3 = 0, D4 = 0, D5 = 0, D6 = 0, D7 = 0, D8 = 0;
#pragma omp simd reduction(+ : v0, v1, v2, P0, P1, P2, P3, P4, P5, P6, P7, P8, D0, D1, D2, D3, D4, D5, D6, D7, D8)
  for (int64_t f = 0; f < Fl; f++) {
    double rx = px - lx[f], ry = py - ly[f], rz = pz - lz[f];
    double cx = dy * rz - dz * ry, cy = dz * rx - dx * rz, cz = dx * ry - dy * rx;
    double cross2 = cx * cx + cy * cy + cz * cz;
    double i1 = 1.0 / std::sqrt(rx * rx + ry * ry + rz * rz + kTiny2);
    double e = dx * rx + dy * ry + dz * rz;
    double iG = 1.0 / (kFourPi * (cross2 + rc2 + kTiny4));
    double co = (1.0 + e * i1) * iG;
    double sf = sl[f];
    double wx = cx * co, wy = cy * co, wz = cz * co;
    Vl[f] += s0 * wx; Vl[CFl + f] += s1 * wy; Vl[2 * CFl + f] += s2 * wz;
    v0 += sf * wx; v1 += sf * wy; v2 += sf * wz;
    // d cross2 / d r = 2 c x d, d cross2 / d d = 2 r x c; d cos1 / d r = d / n1 - e r / n1^3, d cos1 / d d = r / n1
    double k8 = 2.0 * kFourPi * co, i3 = e * i1 * i1 * i1;
    double grx = (dx * i1 - rx * i3 - k8 * (cy * dz - cz * dy)) * iG;
    double gry = (dy * i1 - ry * i3 - k8 * (cz * dx - cx * dz)) * iG;
    double grz = (dz * i1 - rz * i3 - k8 * (cx * dy - cy * dx)) * iG;
    double gdx = (rx * i1 - k8 * (ry * cz - rz * cy)) * iG;
    double gdy = (ry * i1 - k8 * (rz * cx - rx * cz)) * iG;
    double gdz = (rz * i1 - k8 * (rx * cy - ry * cx)) * iG;
    double q = co * sf, ccx = cx * sf, ccy = cy * sf, ccz = cz * sf;
    // d c / d r = d x .: rows (0, -dz, dy), (dz, 0, -dx), (-dy, dx, 0)
    double a00 = ccx * grx, a01 = -q * dz + ccx * gry, a02 = q * dy + ccx * grz;
    double a10 = q * dz + ccy * grx, a11 = ccy * gry, a12 = -q * dx + ccy * grz;
    double a20 = -q * dy + ccz * grx, a21 = q * dx + ccz * gry, a22 = ccz * grz;
    // d c / d d = . x r: rows (0, rz, -ry), (-rz, 0, rx), (ry, -rx, 0)
    D0 += ccx * gdx; D1 += q * rz + ccx * gdy; D2 += -q * ry + ccx * gdz;
    D3 += -q * rz + ccy * gdx; D4 += ccy * gdy; D5 += q * rx + ccy * gdz;
    D6 += q * ry + ccz * gdx; D7 += -q * rx + ccz * gdy; D8 += ccz * gdz;
    jl[f] = a00; jl[Fl + f] = a01; jl[2 * Fl + f] = a02; jl[3 * Fl + f] = a10; jl[4 * Fl + f] = a11;
    jl[5 * Fl + f] = a12; jl[6 * Fl + f] = a20; jl[7 * Fl + f] = a21; jl[8 * Fl + f] = a22;
    P0 += a00; P1 += a01; P2 += a02; P3 += a10; P4 += a11; P5 += a12; P6 += a20; P7 += a21; P8 += a22;
  }
  val[0] += s0 * v0; val[1] += s1 * v1; val[2] += s2 * v2;
  double J[9] = {J0, J1, J2, J3, J4, J5, J6, J7, J8};
  double P[9] = {P0, P1, P2, P3, P4, P5, P6, P7, P8}, D[9] = {D0, D1, D2, D3, D4, D5, D6, D7, D8};
  for (int k = 0; k < 9; k++) { sums[k] = J[k] + P[k]; sums[9 + k] = D[k]; }
}

// Unit-strength velocities per filament: adds sgn[k] v_f,k(p) to V (3 rows of stride
// CF) and Vl (stride CFl), skipping segment `own` (values only: the influence matrices).
void velocity_fields_point(const Lattice &L, const double *p, int64_t own, double rc2, const double *sgn,
                           double *V, int64_t CF, double *Vl, int64_t CFl) {
  const double px = p[0], py = p[1], pz = p[2], s0 = sgn[0], s1 = sgn[1], s2 = sgn[2];
  const int64_t Fs = L.Fs, Fl = L.Fl;
  const double *ax = L.ax.data(), *ay = L.ay.data(), *az = L.az.data();
  const double *bx = L.bx.data(), *by = L.by.data(), *bz = L.bz.data();
#pragma omp simd
  for (int64_t f = 0; f < Fs; f++) {
    double r1x = px - ax[f], r1y = py - ay[f], r1z = pz - az[f];
    double r2x = px - bx[f], r2y = py - by[f], r2z = pz - bz[f];
    double r0x = r1x - r2x, r0y = r1y - r2y, r0z = r1z - r2z;
    double cx = r1y * r2z - r1z * r2y, cy = r1z * r2x - r1x * r2z, cz = r1x * r2y - r1y * r2x;
    double cross2 = cx * cx + cy * cy + cz * cz, r0sq = r0x * r0x + r0y * r0y + r0z * r0z;
    double i1 = 1.0 / std::sqrt(r1x * r1x + r1y * r1y + r1z * r1z + kTiny2);
    double i2 = 1.0 / std::sqrt(r2x * r2x + r2y * r2y + r2z * r2z + kTiny2);
    double proj = r0x * (r1x * i1 - r2x * i2) + r0y * (r1y * i1 - r2y * i2) + r0z * (r1z * i1 - r2z * i2);
    double co = (f == own ? 0.0 : 1.0) * proj / (kFourPi * (cross2 + rc2 * r0sq + kTiny4));
    V[f] += s0 * cx * co; V[CF + f] += s1 * cy * co; V[2 * CF + f] += s2 * cz * co;
  }
  const double dx = L.dx, dy = L.dy, dz = L.dz;
  const double *lx = L.lx.data(), *ly = L.ly.data(), *lz = L.lz.data();
#pragma omp simd
  for (int64_t f = 0; f < Fl; f++) {
    double rx = px - lx[f], ry = py - ly[f], rz = pz - lz[f];
    double cx = dy * rz - dz * ry, cy = dz * rx - dx * rz, cz = dx * ry - dy * rx;
    double cross2 = cx * cx + cy * cy + cz * cz;
    double n1 = std::sqrt(rx * rx + ry * ry + rz * rz + kTiny2);
    double co = (1.0 + (dx * rx + dy * ry + dz * rz) / n1) / (kFourPi * (cross2 + rc2 + kTiny4));
    Vl[f] += s0 * cx * co; Vl[CFl + f] += s1 * cy * co; Vl[2 * CFl + f] += s2 * cz * co;
  }
}

ffi::Error VelocityFields(ffi::Buffer<ffi::F64> X, ffi::Buffer<ffi::F64> E, ffi::Buffer<ffi::F64> d,
                          ffi::Buffer<ffi::S32> ia, ffi::Buffer<ffi::S32> ib, ffi::Buffer<ffi::S32> il,
                          ffi::Buffer<ffi::S32> own, ffi::Buffer<ffi::F64> rc2b, int64_t sym,
                          ffi::ResultBuffer<ffi::F64> Vb, ffi::ResultBuffer<ffi::F64> Vlb) {
  Lattice L = gather(E, d, ia, ib, il);
  const int64_t C = X.dimensions()[0], Fs = L.Fs, Fl = L.Fl;
  if (own.element_count() != C)
    return ffi::Error(ffi::ErrorCode::kInvalidArgument, "jaxwing lattice velocity fields: inconsistent shapes");
  const double *x = X.typed_data(), rc2 = rc2b.typed_data()[0];
  const int32_t *po = own.typed_data();
  double *V = Vb->typed_data(), *Vl = Vlb->typed_data();
  const int64_t CF = C * Fs, CFl = C * Fl;
  parallel_rows(C, Fs + Fl, [&](int64_t lo, int64_t hi) {
    for (int64_t i = lo; i < hi; i++) {
      double *vi = V + i * Fs, *vli = Vl + i * Fl;
      for (int k = 0; k < 3; k++) {
        std::fill(vi + k * CF, vi + k * CF + Fs, 0.0);
        std::fill(vli + k * CFl, vli + k * CFl + Fl, 0.0);
      }
      for (int m = 0; m < (sym ? 2 : 1); m++) {
        double p[3], sgn[3];
        for (int k = 0; k < 3; k++) { sgn[k] = m ? kMirror[k] : 1.0; p[k] = sgn[k] * x[3 * i + k]; }
        velocity_fields_point(L, p, m ? -1 : po[i], rc2, sgn, vi, CF, vli, CFl);
      }
    }
  });
  return ffi::Error::Success();
}

ffi::Error VelocityImpl(bool coef, ffi::Buffer<ffi::F64> X, ffi::Buffer<ffi::F64> E, ffi::Buffer<ffi::F64> d,
                        ffi::Buffer<ffi::F64> s, ffi::Buffer<ffi::F64> sl, ffi::Buffer<ffi::S32> ia,
                        ffi::Buffer<ffi::S32> ib, ffi::Buffer<ffi::S32> il, ffi::Buffer<ffi::S32> own, double rc2,
                        int64_t sym, double *val, double *V, double *Vl, double *jx, double *jd, double *me) {
  Lattice L = gather(E, d, ia, ib, il);
  const int64_t C = X.dimensions()[0], Fs = L.Fs, Fl = L.Fl, K = L.K;
  if (s.element_count() != Fs || sl.element_count() != Fl || own.element_count() != C)
    return ffi::Error(ffi::ErrorCode::kInvalidArgument, "jaxwing lattice velocity: inconsistent shapes");
  const double *x = X.typed_data(), *ps = s.typed_data(), *psl = sl.typed_data();
  const int32_t *po = own.typed_data();
  const int64_t CF = C * Fs, CFl = C * Fl;
  parallel_rows(C, coef ? 4 * (Fs + Fl) : Fs + Fl, [&](int64_t lo, int64_t hi) {
    std::vector<double> j1, j2, jl, acc;
    if (coef) { j1.resize(9 * Fs); j2.resize(9 * Fs); jl.resize(9 * Fl); acc.resize(9 * K); }
    for (int64_t i = lo; i < hi; i++) {
      double *val_i = val + 3 * i;
      val_i[0] = val_i[1] = val_i[2] = 0.0;
      if (!coef) {
        for (int m = 0; m < (sym ? 2 : 1); m++) {
          double p[3], sgn[3];
          for (int k = 0; k < 3; k++) { sgn[k] = m ? kMirror[k] : 1.0; p[k] = sgn[k] * x[3 * i + k]; }
          velocity_value_point(L, p, m ? -1 : po[i], rc2, ps, psl, sgn, val_i);
        }
        continue;
      }
      double *vi = V + i * Fs, *vli = Vl + i * Fl;
      for (int k = 0; k < 3; k++) {
        std::fill(vi + k * CF, vi + k * CF + Fs, 0.0);
        std::fill(vli + k * CFl, vli + k * CFl + Fl, 0.0);
      }
      double *me_i = me + i * 9 * K;  // (3, K, 3): [k][node][j]
      std::fill(acc.begin(), acc.end(), 0.0);
      double ajx[9] = {0}, ajd[9] = {0};
      for (int m = 0; m < (sym ? 2 : 1); m++) {
        double p[3], sgn[3], sums[18], s9[9];
        for (int k = 0; k < 3; k++) { sgn[k] = m ? kMirror[k] : 1.0; p[k] = sgn[k] * x[3 * i + k]; }
        velocity_coef_point(L, p, m ? -1 : po[i], rc2, ps, psl, sgn, val_i, vi, CF, vli, CFl, j1.data(),
                            j2.data(), jl.data(), sums);
        // image: R v(R p): d/dp -> s_k s_j J_kj; nodes and d: s_k J_kj
        for (int k = 0; k < 3; k++)
          for (int j = 0; j < 3; j++) {
            ajx[3 * k + j] += sgn[k] * sgn[j] * sums[3 * k + j];
            ajd[3 * k + j] += sgn[k] * sums[9 + 3 * k + j];
            s9[3 * k + j] = sgn[k];
          }
        // the ends move with their nodes (r1 = p - a): d/da = -d/dr1
        // accumulated node-major ([node][k][j]: one contiguous block per filament end),
        // written out component-major below
        for (int64_t f = 0; f < Fs; f++) {
          double *a = acc.data() + 9 * L.ia[f], *b = acc.data() + 9 * L.ib[f];
          for (int kj = 0; kj < 9; kj++) {
            a[kj] -= s9[kj] * j1[kj * Fs + f];
            b[kj] -= s9[kj] * j2[kj * Fs + f];
          }
        }
        for (int64_t f = 0; f < Fl; f++) {
          double *l = acc.data() + 9 * L.il[f];
          for (int kj = 0; kj < 9; kj++) l[kj] -= s9[kj] * jl[kj * Fl + f];
        }
      }
      for (int k = 0; k < 3; k++)
        for (int64_t n = 0; n < K; n++)
          for (int j = 0; j < 3; j++) me_i[3 * (k * K + n) + j] = acc[9 * n + 3 * k + j];
      for (int k = 0; k < 9; k++) { jx[9 * i + k] = ajx[k]; jd[9 * i + k] = ajd[k]; }
    }
  });
  return ffi::Error::Success();
}

ffi::Error VelocityValue(ffi::Buffer<ffi::F64> X, ffi::Buffer<ffi::F64> E, ffi::Buffer<ffi::F64> d,
                         ffi::Buffer<ffi::F64> s, ffi::Buffer<ffi::F64> sl, ffi::Buffer<ffi::S32> ia,
                         ffi::Buffer<ffi::S32> ib, ffi::Buffer<ffi::S32> il, ffi::Buffer<ffi::S32> own, ffi::Buffer<ffi::F64> rc2b,
                         int64_t sym, ffi::ResultBuffer<ffi::F64> val) {
  return VelocityImpl(false, X, E, d, s, sl, ia, ib, il, own, rc2b.typed_data()[0], sym, val->typed_data(), nullptr, nullptr,
                      nullptr, nullptr, nullptr);
}

ffi::Error VelocityCoef(ffi::Buffer<ffi::F64> X, ffi::Buffer<ffi::F64> E, ffi::Buffer<ffi::F64> d,
                        ffi::Buffer<ffi::F64> s, ffi::Buffer<ffi::F64> sl, ffi::Buffer<ffi::S32> ia,
                        ffi::Buffer<ffi::S32> ib, ffi::Buffer<ffi::S32> il, ffi::Buffer<ffi::S32> own, ffi::Buffer<ffi::F64> rc2b,
                        int64_t sym, ffi::ResultBuffer<ffi::F64> val, ffi::ResultBuffer<ffi::F64> V,
                        ffi::ResultBuffer<ffi::F64> Vl, ffi::ResultBuffer<ffi::F64> jx, ffi::ResultBuffer<ffi::F64> jd,
                        ffi::ResultBuffer<ffi::F64> me) {
  return VelocityImpl(true, X, E, d, s, sl, ia, ib, il, own, rc2b.typed_data()[0], sym, val->typed_data(), V->typed_data(),
                      Vl->typed_data(), jx->typed_data(), jd->typed_data(), me->typed_data());
}

}  // namespace

#define JW_WASH_ARGS                                                                                    \
  ffi::Ffi::Bind()                                                                                      \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::S32>>()                                                                     \
      .Arg<ffi::Buffer<ffi::S32>>()                                                                     \
      .Arg<ffi::Buffer<ffi::S32>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Attr<int64_t>("sym")

XLA_FFI_DEFINE_HANDLER_SYMBOL(JwWashValue, WashValue,
                              JW_WASH_ARGS.Ret<ffi::Buffer<ffi::F64>>().Ret<ffi::Buffer<ffi::F64>>());
XLA_FFI_DEFINE_HANDLER_SYMBOL(JwWashCoef, WashCoef,
                              JW_WASH_ARGS.Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>());

#define JW_VELOCITY_ARGS                                                                                \
  ffi::Ffi::Bind()                                                                                      \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Arg<ffi::Buffer<ffi::S32>>()                                                                     \
      .Arg<ffi::Buffer<ffi::S32>>()                                                                     \
      .Arg<ffi::Buffer<ffi::S32>>()                                                                     \
      .Arg<ffi::Buffer<ffi::S32>>()                                                                     \
      .Arg<ffi::Buffer<ffi::F64>>()                                                                     \
      .Attr<int64_t>("sym")

XLA_FFI_DEFINE_HANDLER_SYMBOL(JwVelocityValue, VelocityValue, JW_VELOCITY_ARGS.Ret<ffi::Buffer<ffi::F64>>());
XLA_FFI_DEFINE_HANDLER_SYMBOL(JwVelocityCoef, VelocityCoef,
                              JW_VELOCITY_ARGS.Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>());
XLA_FFI_DEFINE_HANDLER_SYMBOL(JwVelocityFields, VelocityFields,
                              ffi::Ffi::Bind()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::S32>>()
                                  .Arg<ffi::Buffer<ffi::S32>>()
                                  .Arg<ffi::Buffer<ffi::S32>>()
                                  .Arg<ffi::Buffer<ffi::S32>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Attr<int64_t>("sym")
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>());
