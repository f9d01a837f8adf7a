"""pvs-verify: derive, check and run the passivity-based visual servoing controller of
Morales, Roberti, Toibero and Carelli.

The package import is light on purpose (no casadi, no sympy): the derivations and the numerical
modules are imported where they are used.
"""

__version__ = "0.1.0"
