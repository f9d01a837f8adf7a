"""Runs of the closed loop and what they decide: simulation, the linearised loop, the scipy
reference, the numeric checker, the closed-loop program compared with the Python loop."""
