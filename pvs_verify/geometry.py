"""The geometry stop rule: where a run ends because of what the camera sees (numpy only).

One rule for the simulator (every grid point or camera frame) and for the scenario check at
t = 0: the target behind the camera (status 2), the robot reaching the target (3), the target
outside the image (1); at one index, in that order.
"""

import numpy as np

__all__ = ["ROBOT_RADIUS", "STOP_MESSAGES", "first_stop"]

#: Pioneer 3-DX half length [m] (choice): the robot "reaches" the target when d < D/2 + this.
ROBOT_RADIUS = 0.25

#: Status code of each way the geometry ends a run, and its message.
STOP_MESSAGES = {1: "target left the field of view", 2: "target behind the camera",
                 3: "robot reached the target"}


def first_stop(camera_xz, xi, D, image_width):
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
    xc, zc = camera_xz[:, 0], camera_xz[:, 1]
    behind, near = zc <= 0, np.hypot(xc, zc) <= D / 2 + ROBOT_RADIUS
    bad = behind | near | (np.abs(xi[:, 0]) > image_width / 2)
    if not bad.any():
        return None, 0
    k = int(np.argmax(bad))
    return k, 2 if behind[k] else 3 if near[k] else 1
