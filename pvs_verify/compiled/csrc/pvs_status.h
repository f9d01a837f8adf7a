/* Status codes of the compiled integrators: the one table of codes and messages (read by
 * pvs_verify/native.py for its STATUS_MESSAGES). One line per code: name, value, message. */
#ifndef PVS_STATUS_H
#define PVS_STATUS_H
#define PVS_DONE 0                 /* done: the end of the grid, or the row the hook ended it at */
#define PVS_NONFINITE -1           /* non-finite values in the solution or its derivative */
#define PVS_MAX_STEPS -2           /* step limit reached */
#define PVS_STEP_UNDERFLOW -3      /* step size fell below the rounding limit of t */
#endif
