"""Presets for the paper's three experiments (Section 5).

The paper gives xi_d, the gains, f and (through xi_d and d) D; it does not give the initial poses,
the target's speeds and paths, the frame rate, the control period or the filter gains. The
choices below are ours, kept in this one place and listed in docs/simulate.md:

- experiment 1: robot at the origin heading along x, static target at (1.5, 0.4) m
  (d = 1.55 m, phi = -15 deg), xi_d = (0, 270) px, 40 s;
- experiment 2: target starting at (1.8, 0.2) m moving along x at 0.1 m/s, xi_d = (0, 170) px,
  60 s;
- experiment 3: as experiment 2 plus a lateral sinusoid of 0.3 m amplitude and 30 s period, so
  the target's speed and heading vary (0.1 to 0.12 m/s, +-32 deg), 60 s.

Defaults common to all (scenario.py): Pioneer 3-DX dynamics (martins2009), continuous mode,
exact v_T; the sampled mode runs the camera at 30 fps and the control at 10 Hz.
"""

from .scenario import Scenario

__all__ = ["EXPERIMENTS", "experiment"]

EXPERIMENTS = {
    1: Scenario(name="exp1"),
    2: Scenario(name="exp2", duration=60.0).with_(
        target={"position": (1.8, 0.2), "velocity": (0.1, 0.0)},
        controller={"xi_d": (0.0, 170.0)}),
    3: Scenario(name="exp3", duration=60.0).with_(
        target={"position": (1.8, 0.2), "velocity": (0.1, 0.0), "amplitude": 0.3,
                "period": 30.0},
        controller={"xi_d": (0.0, 170.0)}),
}


def experiment(number: int) -> Scenario:
    """The preset Scenario of one of the paper's experiments (Section 5).

    Parameters
    ----------
    number : int
        1, 2 or 3.

    Returns
    -------
    Scenario

    Raises
    ------
    ValueError
        For any other number.
    """
    try:
        return EXPERIMENTS[int(number)]
    except (KeyError, ValueError):
        raise ValueError(f"experiment must be 1, 2 or 3, got {number!r}") from None
