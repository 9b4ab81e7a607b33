// Softplus(β) and the logistic σ for float, float8 and float16, in FMA-only arithmetic: the one
// definition the pointwise activation (nn_activation.cl) and the GEMM epilogues (nn_gemm.cl) use,
// so a fused and an unfused layer give the same bits.
//
// Why not the builtins: PoCL's vector exp and log1p cost ~90 cycles per float16; as the forward
// GEMM's epilogue they doubled a 128-wide layer (4.2 → 8.0 ms for 32768 × 128 × 128, measured).
// These take ~25 vector operations, one of them a division only in σ.
//
//   e(a) = exp(−a), a ≥ 0: n = round(a·log₂e) (by the 1.5·2²³ shift), r = n·ln2 − a in two parts (Cody–Waite, |r| ≤ ln2/2),
//          exp(r) by its Taylor series to r⁷ (remainder < 5e-9), times 2⁻ⁿ built from the exponent
//          bits. Flushed to 0 for a > 69 (below 1e-30; the absolute error is smaller), so no
//          denormal ever enters the arithmetic (CPUs run those ~100× slower; a trained Softplus(100)
//          network sends most pre-activations there).
//   log1p(e), 0 ≤ e ≤ 1: e·q(e), q the degree-8 Chebyshev interpolant of log1p(e)/e on [0, 1]
//          (relative error 2.0e-7 in float arithmetic, measured against float64 on 400,001 points;
//          exact 0 at e = 0, relative accuracy kept for tiny e, where log(1 + e) would lose it).
//   Softplus_β(z) = (max(βz, 0) + log1p(e(|βz|)))·(1/β),  σ(x) = p for x ≥ 0, e·p for x < 0, p = 1/(1 + e(|x|)).
//   A NaN input stays NaN in both (e(NaN) = NaN), so a NaN in training is seen in the loss, not
//   hidden as a 0; ±∞ give Softplus ∞ / 0 and σ 1 / 0.
#ifndef CTRLAVATAR_NN_SOFTPLUS_CL
#define CTRLAVATAR_NN_SOFTPLUS_CL

#define NN_DEFINE_SOFTPLUS(T, TI)                                                                 \
  inline T nn_exp_neg_##T(const T a) {                                                            \
    /* select, not fmin: fmin(NaN, 70) is 70, which would turn a NaN into a finite value */     \
    const T x = select(a, (T)(70.0f), a > (T)(70.0f));                                            \
    /* n = rint(x·log₂e) by the 1.5·2²³ shift (exact for |t| < 2²²); PoCL's rint is ~15 ops */   \
    const T shifted = fma(x, (T)(1.44269504088896341f), (T)(12582912.0f));                        \
    const T n = shifted - 12582912.0f;                                                            \
    T r = fma(n, (T)(0.693145751953125f), -x); /* ln2 = 0.693145751953125 + 1.4286068e-6 */       \
    r = fma(n, (T)(1.428606765330187045e-06f), r);                                                \
    T p = (T)(1.0f / 5040.0f);                                                                    \
    p = fma(p, r, (T)(1.0f / 720.0f));                                                            \
    p = fma(p, r, (T)(1.0f / 120.0f));                                                            \
    p = fma(p, r, (T)(1.0f / 24.0f));                                                             \
    p = fma(p, r, (T)(1.0f / 6.0f));                                                              \
    p = fma(p, r, (T)(0.5f));                                                                     \
    p = fma(p, r, (T)(1.0f));                                                                     \
    p = fma(p, r, (T)(1.0f));                                                                     \
    /* 2^−n from the exponent bits: n sits in the low mantissa bits of `shifted`; n ≤ 101 */     \
    const T scale = as_##T(((TI)(127 + 0x4B400000) - as_##TI(shifted)) << 23);                    \
    return select(p * scale, (T)(0.0f), a > (T)(69.0f));                                          \
  }                                                                                               \
  inline T nn_log1p01_##T(const T e) {                                                            \
    T q = (T)(5.253457930e-03f);                                                                  \
    q = fma(q, e, (T)(-2.958850749e-02f));                                                        \
    q = fma(q, e, (T)(7.836166769e-02f));                                                         \
    q = fma(q, e, (T)(-1.367477030e-01f));                                                        \
    q = fma(q, e, (T)(1.911143064e-01f));                                                         \
    q = fma(q, e, (T)(-2.484436929e-01f));                                                        \
    q = fma(q, e, (T)(3.331927061e-01f));                                                         \
    q = fma(q, e, (T)(-4.999950230e-01f));                                                        \
    q = fma(q, e, (T)(1.0f));                                                                     \
    return e * q;                                                                                 \
  }                                                                                               \
  inline T nn_softplus_##T(const T z, const float beta) {                                         \
    const T bz = beta * z;                                                                        \
    return (fmax(bz, (T)(0.0f)) + nn_log1p01_##T(nn_exp_neg_##T(fabs(bz)))) * (1.0f / beta);      \
  }                                                                                               \
  inline T nn_sigmoid_##T(const T x) {                                                            \
    const T e = nn_exp_neg_##T(fabs(x));                                                          \
    const T p = (T)(1.0f) / ((T)(1.0f) + e);                                                      \
    return select(e * p, p, x >= (T)(0.0f));                                                      \
  }

NN_DEFINE_SOFTPLUS(float, int)
NN_DEFINE_SOFTPLUS(float8, int8)
NN_DEFINE_SOFTPLUS(float16, int16)

#endif
