"""The paper's printed numbers and the identified dynamic parameters: plain numbers, one place.

Both sides import them: the symbolic checks (:mod:`derivations`) and the scenario
defaults (:mod:`pvs_verify.model.scenario`). No sympy, no casadi. Sources are in
``docs/conventions.md``.
"""

__all__ = ["PAPER_GAINS", "PAPER_KC", "PAPER_CAMERA", "PAPER_XI_D", "PAPER_COMPENSATION",
           "PIONEER_PARAMETERS", "PIONEER_MAX_SPEED", "PIONEER_MAX_TURN_RATE", "GAIN_NAMES",
           "COMPENSATION_NAMES", "FORMULA_NAMES", "GAIN_KEYS", "OUTPUT_KEYS"]

#: Gains of K(xi_tilde) (55), Section 5, in the order of the ``gains`` input of the Functions.
PAPER_GAINS = {"k1": 0.25, "k2": 15.0, "a1": 70.0, "a2": 100.0, "b1": 20.0, "b2": 30.0,
               "c1": 30.0, "c2": 20.0}
GAIN_NAMES = tuple(PAPER_GAINS)
#: Kc = diag(70, 4) of (23), Section 5.
PAPER_KC = (70.0, 4.0)
#: Focal length f [px] and target diameter D [m] (270 px * 0.63 m / 850 px, Section 5).
PAPER_CAMERA = {"f": 850.0, "D": 0.2}
#: Desired features xi_d [px] of experiment 1.
PAPER_XI_D = (0.0, 270.0)
#: Compensation gains of (32), Section 5: l_v, k_v, l_omega, k_omega.
PAPER_COMPENSATION = {"l_v": 0.01, "k_v": 0.05, "l_omega": 0.03, "k_omega": 0.12}
COMPENSATION_NAMES = tuple(PAPER_COMPENSATION)

#: The names a user's controller formula may use besides its gains (scenario ``[controller]``
#: keys of :data:`GAIN_KEYS` and :data:`OUTPUT_KEYS`): the features x_m [px], d_m [px], the
#: errors xi_tilde_i = xi_i - xi_d_i [px], the goal xi_d1, xi_d2 [px], f [px] and D [m].
FORMULA_NAMES = ("x_m", "d_m", "xi_tilde_1", "xi_tilde_2", "xi_d1", "xi_d2", "f", "D")
#: The entries of a user's gain matrix K (K11 and K22 required, K12 and K21 optional) and of
#: a user's passive output v_xi (both or neither).
GAIN_KEYS = ("K11", "K22", "K12", "K21")
OUTPUT_KEYS = ("v_xi_1", "v_xi_2")

#: Identified Pioneer 3-DX parameters theta_1..theta_6 of (29) (the paper's reference [21]).
PIONEER_PARAMETERS = {
    "martins2009": (0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768),   # with laser
    "martins2018": (0.5338, 0.2168, -0.0134, 0.9560, -0.0843, 1.0590),     # without laser
}
#: Pioneer 3-DX top translational speed [m/s] and turn rate [rad/s] (300 deg/s), from the
#: manufacturer's specification.
PIONEER_MAX_SPEED = 1.2
PIONEER_MAX_TURN_RATE = 5.236
