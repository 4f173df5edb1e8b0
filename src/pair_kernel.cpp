#include "pair_kernel.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#if defined(__AVX512F__) && defined(__AVX512DQ__) && defined(__AVX512VL__)
#define GRANSHEAR_PAIR_AVX512 1
#include <immintrin.h>
// GCC 12's intrinsics fill unused lanes from _mm512_undefined_pd(), which its own
// -Wmaybe-uninitialized then reports at every call.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace gs {

namespace {

constexpr int kLanes = 8;  // partial sums of the dissipation (one per AVX-512 lane)

double sum_lanes(const std::array<double, kLanes>& p) {
  double s = 0.0;
  for (const double v : p) s += v;
  return s;
}

}  // namespace

FixedPoint FixedPoint::for_contacts(double kn_max, double r_max) {
  FixedPoint f;
  const double f_max = kn_max * 2.0 * r_max;
  if (!(f_max > 0.0) || !std::isfinite(f_max)) return f;
  // 2^e > f_max: q = 2^(e - 55) puts f_max below 2^55 q; torques |R F_s| + |M| < 2 r_max f_max
  // for mu, mu_r <= 1, so the same for r_max f_max.
  const int e_force = std::ilogb(f_max) + 1;
  const int e_torque = std::ilogb(f_max * r_max) + 1;
  f.q_force = std::ldexp(1.0, e_force - kBits);
  f.q_torque = std::ldexp(1.0, e_torque - kBits);
  f.inv_force = std::ldexp(1.0, kBits - e_force);
  f.inv_torque = std::ldexp(1.0, kBits - e_torque);
  return f;
}

void pack_particle_records(double* rec, const Particles& p, std::int64_t lo, std::int64_t hi) {
  for (std::int64_t q = lo; q < hi; ++q) {
    double* out = rec + kRecordSize * q;
    out[kRecX] = p.x[q];
    out[kRecY] = p.y[q];
    out[kRecR] = p.r[q];
    out[kRecInvM] = p.inv_m[q];
    out[kRecVx] = p.vx[q];
    out[kRecVy] = p.vy[q];
    out[kRecW] = p.w[q];
    out[kRecInvI] = p.inv_i[q];
  }
}

void unpack_particle_records(const double* rec, Particles& p, std::int64_t lo, std::int64_t hi) {
  for (std::int64_t q = lo; q < hi; ++q) {
    const double* in = rec + kRecordSize * q;
    p.x[q] = in[kRecX];
    p.y[q] = in[kRecY];
    p.vx[q] = in[kRecVx];
    p.vy[q] = in[kRecVy];
    p.w[q] = in[kRecW];
  }
}

PairEnergy pair_forces_scalar(const PairKernelData& d, std::int32_t lo, std::int32_t hi) {
  const ContactConstants& c = d.c;
  const double half_inv_ks = c.half_inv_ks;
  std::array<double, kLanes> e_slip{}, e_roll{};
  for (std::int32_t k = lo; k < hi; ++k) {
    const int lane = (k - lo) & (kLanes - 1);
    const std::int32_t i = d.ci[k], j = d.cj[k];
    const double* __restrict pi = d.rec + kRecordSize * static_cast<std::size_t>(i);
    const double* __restrict pj = d.rec + kRecordSize * static_cast<std::size_t>(j);
    const double dx = pj[kRecX] - pi[kRecX], dy = pj[kRecY] - pi[kRecY];
    const double rsum = pi[kRecR] + pj[kRecR];
    const double d2 = dx * dx + dy * dy;
    if (d2 > rsum * rsum || d2 == 0.0) {
      // Not touching: no force, and the history is reset. Energy left in the shear and rolling
      // springs of a contact that just opened is lost to friction.
      const double f0 = d.fs[k], m0 = d.moment[k];
      e_slip[lane] += f0 * f0 * half_inv_ks;
      e_roll[lane] += m0 * m0 * half_inv_ks * d.inv_rbar2[k];
      d.fs[k] = 0.0;
      d.moment[k] = 0.0;
      d.fn[k] = 0.0;
      continue;
    }
    const double dist = std::sqrt(d2);
    const double inv = 1.0 / dist;
    const Vec2 nrm{dx * inv, dy * inv};
    const double m_eff = c.dashpots ? 1.0 / (pi[kRecInvM] + pj[kRecInvM]) : 0.0;
    ContactHistory h{d.fs[k], d.moment[k]};
    const ContactResult res = evaluate_contact(
        c, nrm, rsum - dist, Vec2{pj[kRecVx] - pi[kRecVx], pj[kRecVy] - pi[kRecVy]}, pi[kRecW],
        pj[kRecW], pi[kRecR], pj[kRecR], d.rbar[k], d.inv_rbar2[k], m_eff, d.dt, h);
    d.fs[k] = h.shear_force;
    d.moment[k] = h.moment;
    d.fn[k] = res.normal_force;
    const std::int64_t fx = to_fixed(res.force_on_j.x, d.fixed.inv_force);
    const std::int64_t fy = to_fixed(res.force_on_j.y, d.fixed.inv_force);
    const std::int32_t jw = j >= d.j_split ? j + d.j_shift : j;
    std::int64_t* __restrict ai = d.acc + 4 * static_cast<std::size_t>(i);
    std::int64_t* __restrict aj = d.acc + 4 * static_cast<std::size_t>(jw);
    ai[0] -= fx;
    ai[1] -= fy;
    ai[2] += to_fixed(res.torque_i, d.fixed.inv_torque);
    aj[0] += fx;
    aj[1] += fy;
    aj[2] += to_fixed(res.torque_j, d.fixed.inv_torque);
    e_slip[lane] += res.slip_energy;
    e_roll[lane] += res.rolling_energy;
    if (c.dashpots) {
      d.dash_fx[i] -= res.dashpot_on_j.x;
      d.dash_fy[i] -= res.dashpot_on_j.y;
      d.dash_t[i] -= pi[kRecR] * res.dashpot_torque;
      d.dash_fx[j] += res.dashpot_on_j.x;
      d.dash_fy[j] += res.dashpot_on_j.y;
      d.dash_t[j] -= pj[kRecR] * res.dashpot_torque;
    }
  }
  return {sum_lanes(e_slip), sum_lanes(e_roll)};
}

#ifdef GRANSHEAR_PAIR_AVX512

bool pair_simd_available() {
  return true;
}

namespace {

// Components c, c + 1, c + 2 of eight particle records (8 doubles each, 64-byte aligned) as three
// vectors, lane l from record idx[l]: eight 4-wide loads and a transpose, the values unchanged.
inline void load_records(const double* rec, const std::int32_t* idx, int c, __m512d& a, __m512d& b,
                         __m512d& e) {
  auto row = [&](int l) { return _mm256_load_pd(rec + 8 * static_cast<std::size_t>(idx[l]) + c); };
  // z0 = (row 0 | row 2), z1 = (row 1 | row 3), z2 = (row 4 | row 6), z3 = (row 5 | row 7)
  const __m512d z0 = _mm512_insertf64x4(_mm512_castpd256_pd512(row(0)), row(2), 1);
  const __m512d z1 = _mm512_insertf64x4(_mm512_castpd256_pd512(row(1)), row(3), 1);
  const __m512d z2 = _mm512_insertf64x4(_mm512_castpd256_pd512(row(4)), row(6), 1);
  const __m512d z3 = _mm512_insertf64x4(_mm512_castpd256_pd512(row(5)), row(7), 1);
  // Within each 128-bit block: (first components, third components) and (second, fourth).
  const __m512d t0 = _mm512_unpacklo_pd(z0, z1), t1 = _mm512_unpackhi_pd(z0, z1);
  const __m512d t2 = _mm512_unpacklo_pd(z2, z3), t3 = _mm512_unpackhi_pd(z2, z3);
  a = _mm512_shuffle_f64x2(t0, t2, 0x88);  // blocks 0, 2 of t0 then of t2: rows 0-7
  b = _mm512_shuffle_f64x2(t1, t3, 0x88);
  e = _mm512_shuffle_f64x2(t0, t2, 0xDD);  // blocks 1, 3
}

// Each line below is the vector form of one line of pair_forces_scalar/evaluate_contact, with the
// same operands in the same order (no FMA: the build disables contraction), so every lane rounds
// as the scalar code does. Comparisons use the predicates that treat NaN as the scalar code does.
template <bool Rolling>
PairEnergy simd_range(const PairKernelData& d, std::int32_t lo, std::int32_t hi) {
  const ContactConstants& c = d.c;
  const __m512d zero = _mm512_setzero_pd();
  const __m512d one = _mm512_set1_pd(1.0);
  const __m512d sign = _mm512_set1_pd(-0.0);
  const __m512d minus_half = _mm512_set1_pd(-0.5);
  const __m512d kn = _mm512_set1_pd(c.kn), ks = _mm512_set1_pd(c.ks);
  const __m512d mu = _mm512_set1_pd(c.mu), mur = _mm512_set1_pd(c.mur);
  const __m512d hik = _mm512_set1_pd(c.half_inv_ks);
  const __m512d dt = _mm512_set1_pd(d.dt);
  const __m512d inv_f = _mm512_set1_pd(d.fixed.inv_force);
  const __m512d inv_t = _mm512_set1_pd(d.fixed.inv_torque);
  const __m512i izero = _mm512_setzero_si512();
  const __m256i split = _mm256_set1_epi32(d.j_split), shift = _mm256_set1_epi32(d.j_shift);
  __m512d e_slip = zero, e_roll = zero;
  alignas(32) std::int32_t bi[kLanes], bj[kLanes], bjw[kLanes];

  for (std::int32_t k = lo; k < hi; k += kLanes) {
    const int nv = std::min<std::int32_t>(kLanes, hi - k);
    const __mmask8 valid = static_cast<__mmask8>(nv == kLanes ? 0xFF : (1u << nv) - 1u);
    // Lanes past the end take the first lane's particle i: they read it and add 0 to it, a
    // particle this range writes anyway (a particle of another range would be a data race).
    const __m256i first = _mm256_set1_epi32(d.ci[k]);
    const __m256i vi = _mm256_mask_loadu_epi32(first, valid, d.ci + k);
    const __m256i vj = _mm256_mask_loadu_epi32(first, valid, d.cj + k);
    _mm256_store_si256(reinterpret_cast<__m256i*>(bi), vi);
    _mm256_store_si256(reinterpret_cast<__m256i*>(bj), vj);
    __m512d xi, yi, ri, xj, yj, rj;
    load_records(d.rec, bi, 0, xi, yi, ri);
    load_records(d.rec, bj, 0, xj, yj, rj);

    const __m512d dx = _mm512_sub_pd(xj, xi), dy = _mm512_sub_pd(yj, yi);
    const __m512d rsum = _mm512_add_pd(ri, rj);
    const __m512d d2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
    // touching = !(d2 > rsum^2 || d2 == 0)
    const __mmask8 touch =
        _mm512_mask_cmp_pd_mask(_mm512_cmp_pd_mask(d2, _mm512_mul_pd(rsum, rsum), _CMP_NGT_UQ), d2,
                                zero, _CMP_NEQ_UQ) &
        valid;

    const __m512d fs_old = _mm512_maskz_loadu_pd(valid, d.fs + k);
    const __m512d m_old = _mm512_maskz_loadu_pd(valid, d.moment + k);
    const __m512d irb2 = _mm512_maskz_loadu_pd(valid, d.inv_rbar2 + k);
    // Energy of the springs of contacts that opened: f0^2 / (2 ks), m0^2 / (2 ks rbar^2).
    const __m512d open_slip = _mm512_mul_pd(_mm512_mul_pd(fs_old, fs_old), hik);
    const __m512d open_roll = _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(m_old, m_old), hik), irb2);

    __m512d fx = zero, fy = zero, ti = zero, tj = zero;
    __m512d fs_new = zero, m_new = zero, fn = zero;
    __m512d slip = open_slip, roll = open_roll;
    if (touch) {
      __m512d vxi, vyi, wi, vxj, vyj, wj;
      load_records(d.rec, bi, 4, vxi, vyi, wi);
      load_records(d.rec, bj, 4, vxj, vyj, wj);
      const __m512d dist = _mm512_sqrt_pd(d2);
      const __m512d inv = _mm512_div_pd(one, dist);
      const __m512d nx = _mm512_mul_pd(dx, inv), ny = _mm512_mul_pd(dy, inv);
      const __m512d fnv = _mm512_mul_pd(kn, _mm512_sub_pd(rsum, dist));
      const __m512d tx = _mm512_xor_pd(ny, sign), ty = nx;  // t = perp(n) = (-n_y, n_x)
      const __m512d dvx = _mm512_sub_pd(vxj, vxi), dvy = _mm512_sub_pd(vyj, vyi);
      // vt = dot(dv, t) - (wi ri + wj rj); du = vt dt
      const __m512d vt =
          _mm512_sub_pd(_mm512_add_pd(_mm512_mul_pd(dvx, tx), _mm512_mul_pd(dvy, ty)),
                        _mm512_add_pd(_mm512_mul_pd(wi, ri), _mm512_mul_pd(wj, rj)));
      const __m512d du = _mm512_mul_pd(vt, dt);
      const __m512d fs_trial = _mm512_sub_pd(fs_old, _mm512_mul_pd(ks, du));
      const __m512d fs_max = _mm512_mul_pd(mu, fnv);
      // clamp_abs: std::min(std::max(x, -m), m)
      const __m512d fs =
          _mm512_min_pd(fs_max, _mm512_max_pd(_mm512_xor_pd(fs_max, sign), fs_trial));
      const __mmask8 sliding = _mm512_cmp_pd_mask(fs, fs_trial, _CMP_NEQ_UQ);
      const __m512d e_s = _mm512_sub_pd(
          _mm512_mul_pd(_mm512_mul_pd(minus_half, _mm512_add_pd(fs_old, fs)), du),
          _mm512_mul_pd(_mm512_sub_pd(_mm512_mul_pd(fs, fs), _mm512_mul_pd(fs_old, fs_old)), hik));
      __m512d m = zero, e_r = zero, m_store = m_old;
      if constexpr (Rolling) {
        const __m512d rb = _mm512_maskz_loadu_pd(valid, d.rbar + k);
        const __m512d kr = _mm512_mul_pd(_mm512_mul_pd(ks, rb), rb);
        const __m512d dtheta = _mm512_mul_pd(_mm512_sub_pd(wi, wj), dt);
        const __m512d m_trial = _mm512_sub_pd(m_old, _mm512_mul_pd(kr, dtheta));
        const __m512d m_max = _mm512_mul_pd(_mm512_mul_pd(mur, rb), fnv);
        m = _mm512_min_pd(m_max, _mm512_max_pd(_mm512_xor_pd(m_max, sign), m_trial));
        const __m512d e = _mm512_sub_pd(
            _mm512_mul_pd(_mm512_mul_pd(minus_half, _mm512_add_pd(m_old, m)), dtheta),
            _mm512_mul_pd(
                _mm512_mul_pd(_mm512_sub_pd(_mm512_mul_pd(m, m), _mm512_mul_pd(m_old, m_old)), hik),
                irb2));
        e_r = _mm512_maskz_mov_pd(_mm512_cmp_pd_mask(m, m_trial, _CMP_NEQ_UQ), e);
        m_store = m;
      }
      // force on j = fn n + fs t; torques -ri fs + m on i, -rj fs - m on j
      fx = _mm512_maskz_mov_pd(touch, _mm512_add_pd(_mm512_mul_pd(fnv, nx), _mm512_mul_pd(fs, tx)));
      fy = _mm512_maskz_mov_pd(touch, _mm512_add_pd(_mm512_mul_pd(fnv, ny), _mm512_mul_pd(fs, ty)));
      ti = _mm512_maskz_mov_pd(touch, _mm512_add_pd(_mm512_mul_pd(_mm512_xor_pd(ri, sign), fs), m));
      tj = _mm512_maskz_mov_pd(touch, _mm512_sub_pd(_mm512_mul_pd(_mm512_xor_pd(rj, sign), fs), m));
      fs_new = _mm512_maskz_mov_pd(touch, fs);
      m_new = _mm512_maskz_mov_pd(touch, m_store);
      fn = _mm512_maskz_mov_pd(touch, fnv);
      slip = _mm512_mask_mov_pd(open_slip, touch, _mm512_maskz_mov_pd(sliding, e_s));
      roll = _mm512_mask_mov_pd(open_roll, touch, e_r);
    }
    _mm512_mask_storeu_pd(d.fs + k, valid, fs_new);
    _mm512_mask_storeu_pd(d.moment + k, valid, m_new);
    _mm512_mask_storeu_pd(d.fn + k, valid, fn);
    e_slip = _mm512_mask_add_pd(e_slip, valid, e_slip, slip);
    e_roll = _mm512_mask_add_pd(e_roll, valid, e_roll, roll);
    if (!touch) continue;
    // Fixed point (see FixedPoint): each component rounded to an integer once, as the scalar loop
    // does; lanes not touching or past the end hold +0.0, i.e. 0, and add nothing. Lane l adds
    // (-F_x, -F_y, T_i, 0) to particle i's accumulator and (F_x, F_y, T_j, 0) to particle j's,
    // each with one 4-wide integer add.
    const __m512i ifx = _mm512_cvtpd_epi64(_mm512_mul_pd(fx, inv_f));
    const __m512i ify = _mm512_cvtpd_epi64(_mm512_mul_pd(fy, inv_f));
    const __m512i iti = _mm512_cvtpd_epi64(_mm512_mul_pd(ti, inv_t));
    const __m512i itj = _mm512_cvtpd_epi64(_mm512_mul_pd(tj, inv_t));
    const __m512i nfx = _mm512_sub_epi64(izero, ifx), nfy = _mm512_sub_epi64(izero, ify);
    // Particles j at or above j_split are written at j + j_shift (a run boundary).
    const __m256i vjw = _mm256_mask_add_epi32(vj, _mm256_cmpge_epi32_mask(vj, split), vj, shift);
    _mm256_store_si256(reinterpret_cast<__m256i*>(bjw), vjw);
    // Rows (A_l, B_l, C_l, 0) for two lanes per register: lanes 0 and 2 from the even-lane
    // unpacks, lanes 4 and 6 from the same with the upper index set, 1/3/5/7 from the odd ones.
    const __m512i lo_idx = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);
    const __m512i hi_idx = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
    const __m512i abi_e = _mm512_unpacklo_epi64(nfx, nfy), abi_o = _mm512_unpackhi_epi64(nfx, nfy);
    const __m512i abj_e = _mm512_unpacklo_epi64(ifx, ify), abj_o = _mm512_unpackhi_epi64(ifx, ify);
    const __m512i ci_e = _mm512_unpacklo_epi64(iti, izero),
                  ci_o = _mm512_unpackhi_epi64(iti, izero);
    const __m512i cj_e = _mm512_unpacklo_epi64(itj, izero),
                  cj_o = _mm512_unpackhi_epi64(itj, izero);
    __m512i rows_i[4], rows_j[4];  // rows_x[q] holds lanes (0,2), (1,3), (4,6), (5,7)
    rows_i[0] = _mm512_permutex2var_epi64(abi_e, lo_idx, ci_e);
    rows_i[1] = _mm512_permutex2var_epi64(abi_o, lo_idx, ci_o);
    rows_i[2] = _mm512_permutex2var_epi64(abi_e, hi_idx, ci_e);
    rows_i[3] = _mm512_permutex2var_epi64(abi_o, hi_idx, ci_o);
    rows_j[0] = _mm512_permutex2var_epi64(abj_e, lo_idx, cj_e);
    rows_j[1] = _mm512_permutex2var_epi64(abj_o, lo_idx, cj_o);
    rows_j[2] = _mm512_permutex2var_epi64(abj_e, hi_idx, cj_e);
    rows_j[3] = _mm512_permutex2var_epi64(abj_o, hi_idx, cj_o);
    std::int64_t* __restrict acc = d.acc;
    for (int l = 0; l < kLanes; ++l) {
      // lane l sits in register (l >> 2) * 2 + (l & 1), half (l >> 1) & 1
      const int q = ((l >> 2) << 1) | (l & 1);
      const bool upper = ((l >> 1) & 1) != 0;
      const __m256i vi_row =
          upper ? _mm512_extracti64x4_epi64(rows_i[q], 1) : _mm512_castsi512_si256(rows_i[q]);
      const __m256i vj_row =
          upper ? _mm512_extracti64x4_epi64(rows_j[q], 1) : _mm512_castsi512_si256(rows_j[q]);
      auto* pi = reinterpret_cast<__m256i*>(acc + 4 * static_cast<std::size_t>(bi[l]));
      _mm256_store_si256(pi, _mm256_add_epi64(_mm256_load_si256(pi), vi_row));
      auto* pj = reinterpret_cast<__m256i*>(acc + 4 * static_cast<std::size_t>(bjw[l]));
      _mm256_store_si256(pj, _mm256_add_epi64(_mm256_load_si256(pj), vj_row));
    }
  }
  alignas(64) std::array<double, kLanes> ps{}, pr{};
  _mm512_store_pd(ps.data(), e_slip);
  _mm512_store_pd(pr.data(), e_roll);
  return {sum_lanes(ps), sum_lanes(pr)};
}

}  // namespace

PairEnergy pair_forces_simd(const PairKernelData& d, std::int32_t lo, std::int32_t hi) {
  if (d.c.dashpots) return pair_forces_scalar(d, lo, hi);
  return d.c.rolling ? simd_range<true>(d, lo, hi) : simd_range<false>(d, lo, hi);
}

#else

bool pair_simd_available() {
  return false;
}

PairEnergy pair_forces_simd(const PairKernelData& d, std::int32_t lo, std::int32_t hi) {
  return pair_forces_scalar(d, lo, hi);
}

#endif

}  // namespace gs
