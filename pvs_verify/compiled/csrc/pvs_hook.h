/* The drivers' row hook: after writing output row k (row 0, the initial state, included), a
 * driver calls hook->row(hook->ctx, k, row) where hook is not NULL. A nonzero return ends the
 * run there: k + 1 rows reached, and the status it had (PVS_DONE unless it failed before). The
 * rows before it are those of the run without the hook, bit for bit: the hook reads them only. */
#ifndef PVS_HOOK_H
#define PVS_HOOK_H
typedef struct {
    int (*row)(void *ctx, int k, const double *row);
    void *ctx;
} pvs_row_hook;
#define PVS_ROW_ENDS(h, k, r) ((h) != 0 && (h)->row((h)->ctx, (k), (r)))
#endif
