"""The target-velocity estimate: the alpha-beta filter (the paper's reference [15]; Kalata,
"The tracking index", IEEE Trans. Aerosp. Electron. Syst. 20 (1984)) on the target position
reconstructed from the features, and its continuous-time limit, which the continuous closed loop
integrates.
"""

from typing import Any

__all__ = ["alpha_beta_step", "continuous_observer"]


# The arguments are numbers, numpy arrays, sympy or casadi expressions alike: Any.
def alpha_beta_step(x: Any, v: Any, z: Any, period: Any, alpha: Any,
                    beta: Any) -> tuple[Any, Any]:
    """One frame: predict x- = x + T v, v- = v; residual r = z - x-; correct x = x- + alpha r,
    v = v- + (beta / T) r. Returns (x_next, v_next)."""
    predicted = x + period * v
    residual = z - predicted
    return predicted + alpha * residual, v + beta / period * residual


def continuous_observer(x: Any, v: Any, z: Any, l_position: Any,
                        l_velocity: Any) -> tuple[Any, Any]:
    """The filter's limit for small T: x_dot = v + l1 (z - x), v_dot = l2 (z - x), with
    l1 = alpha / T and l2 = beta / T^2. Returns (x_dot, v_dot)."""
    residual = z - x
    return v + l_position * residual, l_velocity * residual

