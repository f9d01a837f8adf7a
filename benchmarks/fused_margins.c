/* The margins of the grid stage of the batched check (pvs_verify.numeric.checker._grid_stage)
 * in one C pass a run and claim, for benchmarks/bench_fused_margins.py: a route measured, not
 * the package's. Appended to the casadi code of the claims' sides (pvs_claim_<k>: (q[7], V0,
 * eps, lam) -> (lhs, rhs), the formulas of pvs_verify.model.numeric_claims) and the table
 * pvs_reads (per claim: bit c set where it reads integral c, bit 7 where it reads lam).
 *
 * Of each run's first n points: the margin f = rhs - lhs at each (into fo where not NULL, NaN
 * after n), the first index of its lowest value and that value (numpy's argmin and min of a
 * curve without NaN), the sides there, the largest |second difference| (numpy's
 * max(abs(diff(f, 2)), initial=0)), and whether a NaN is in the margin or in a number the
 * claim reads (numpy's maximum passes a NaN on where C's fmax drops it). */
#define PVS_CLAIM_RUN(K) \
static void pvs_run_##K(int n, int width, const double *r, int row_stride, const double *V0, \
                        const double *eps, const double *lam, double *fo, int *i_o, \
                        double *at_o, double *lhs_o, double *rhs_o, int *nan_o, \
                        double *dip_o) { \
  double scratch[PVS_MAX_WIDTH], *f = fo ? fo : scratch, best, d_prev = 0, dip = 0, lhs, rhs; \
  casadi_real w[64]; \
  casadi_int iw[1]; \
  int at = 0, nan = 0, i, c; \
  for (i = 0; i < n; ++i) { \
    const double *row = r + (int64_t)i * row_stride; \
    double lam_i = lam ? lam[i] : 0; \
    const double *arg[4] = {row, V0, eps, &lam_i}; \
    double *res[2] = {&lhs, &rhs}; \
    pvs_claim_##K(arg, res, iw, w, 0); \
    f[i] = rhs - lhs; \
    for (c = 0; c < PVS_NQ; ++c) nan |= ((pvs_reads[K] >> c) & 1) && isnan(row[c]); \
    nan |= (((pvs_reads[K] >> PVS_NQ) & 1) && isnan(lam_i)) || isnan(f[i]); \
  } \
  best = n ? f[0] : NAN; \
  for (i = 1; i < n; ++i) \
    if (f[i] < best) { best = f[i]; at = i; } \
  if (n > 1) d_prev = f[1] - f[0]; \
  for (i = 2; i < n; ++i) { \
    double d = f[i] - f[i - 1], s = fabs(d - d_prev); \
    if (!(s <= dip) && !isnan(dip)) dip = s;    /* numpy's max: a NaN stays */ \
    d_prev = d; \
  } \
  if (fo) \
    for (i = n; i < width; ++i) fo[i] = NAN; \
  { \
    double lam_i = lam ? lam[at] : 0; \
    const double *arg[4] = {r + (int64_t)at * row_stride, V0, eps, &lam_i}; \
    double *res[2] = {&lhs, &rhs}; \
    pvs_claim_##K(arg, res, iw, w, 0); \
  } \
  *i_o = at; *at_o = best; *lhs_o = lhs; *rhs_o = rhs; *nan_o = nan; *dip_o = dip; \
}

PVS_CLAIMS_RUNS

typedef void (*pvs_run_fn)(int, int, const double *, int, const double *, const double *,
                           const double *, double *, int *, double *, double *, double *, int *,
                           double *);
static const pvs_run_fn pvs_runs[] = {PVS_CLAIMS_TABLE};

/* The nk claims ks of m runs (run j's point i at rows + run_at[j] + i * row_stride, its
 * integrals from there, lam at lam + j * lam_stride + i where not NULL): the outputs of claim
 * h and run j at [h * m + j] (fo at [(h * m + j) * width]). */
CASADI_SYMBOL_EXPORT int pvs_fused_margins(int nk, const int *ks, int m, int width,
    const double *rows, const int64_t *run_at, int row_stride, const int *n, const double *V0,
    const double *eps, const double *lam, int64_t lam_stride, double *fo, int *i_o, double *at_o,
    double *lhs_o, double *rhs_o, int *nan_o, double *dip_o) {
  int j, h;
  if (width > PVS_MAX_WIDTH) return 1;
  for (j = 0; j < m; ++j)
    for (h = 0; h < nk; ++h) {
      int64_t o = (int64_t)h * m + j;
      pvs_runs[ks[h]](n[j], width, rows + run_at[j], row_stride, V0 + j, eps + j,
                      lam ? lam + j * lam_stride : 0, fo ? fo + o * width : 0, i_o + o,
                      at_o + o, lhs_o + o, rhs_o + o, nan_o + o, dip_o + o);
    }
  return 0;
}
