"""The geometry stop rule: where a run ends because of what the camera sees.

One rule for the simulator (every grid point or camera frame, in numpy or, as casadi
expressions, in the compiled C) and for the scenario check at t = 0: the target behind the
camera (status 2), the robot reaching the target (3), the target outside the image (1); at one
index, in that order.
"""

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["ROBOT_RADIUS", "STOP_MESSAGES", "first_stop", "stop_conditions", "stop_code"]

#: Pioneer 3-DX half length [m] (choice): the robot "reaches" the target when d < D/2 + this.
ROBOT_RADIUS = 0.25

#: Status code of each way the geometry ends a run, and its message.
STOP_MESSAGES = {1: "target left the field of view", 2: "target behind the camera",
                 3: "robot reached the target"}


# Numpy arrays or casadi expressions alike: Any.
def stop_conditions(xc: Any, zc: Any, x_m: Any, D: Any, image_width: Any) -> tuple[Any, Any, Any]:
    """The three ways the geometry ends a run, as (behind, near, out) of the target centre
    (xc, zc) in the camera frame [m] and its image x-coordinate x_m [px]: elementwise on numpy
    arrays, or as casadi expressions (the compiled sampled loop); a row's code is 2 if behind,
    else 3 if near, else 1 if out (:data:`STOP_MESSAGES`)."""
    return zc <= 0, (xc ** 2 + zc ** 2) ** 0.5 <= D / 2 + ROBOT_RADIUS, abs(x_m) > image_width / 2


def stop_code(xc: Any, zc: Any, x_m: Any, D: Any, image_width: Any) -> Any:
    """The code of :data:`STOP_MESSAGES` with which the geometry ends a run at one point (0:
    it does not), as a casadi expression of the arguments of :func:`stop_conditions`: 2 if
    behind, else 3 if near, else 1 if out, the order of :func:`first_stop`."""
    import casadi as ca        # here: a scenario's module, which imports this one, loads none

    behind, near, out = stop_conditions(xc, zc, x_m, D, image_width)
    return ca.if_else(behind, 2, ca.if_else(near, 3, ca.if_else(out, 1, 0)))


def first_stop(camera_xz: ArrayLike, xi: ArrayLike, D: float,
               image_width: float) -> tuple[int | None, int]:
    """First row where the geometry ends the run, and its status.

    Parameters
    ----------
    camera_xz : array (n, 2)
        Target centre in the camera frame (x_Tmc to the right, z_Tmc along the heading) [m].
    xi : array (n, 2)
        Image features (x_m, d_m) [px].
    D : float
        Target diameter [m].
    image_width : float
        Image width [px]; the target is in view while |x_m| <= image_width / 2.

    Returns
    -------
    (int or None, int)
        The first bad row and its code of :data:`STOP_MESSAGES`, or (None, 0).
    """
    camera_xz, xi = np.atleast_2d(camera_xz), np.atleast_2d(xi)
    behind, near, out = stop_conditions(camera_xz[:, 0], camera_xz[:, 1], xi[:, 0], D,
                                        image_width)
    bad = behind | near | out
    if not bad.any():
        return None, 0
    k = int(np.argmax(bad))
    return k, 2 if behind[k] else 3 if near[k] else 1
