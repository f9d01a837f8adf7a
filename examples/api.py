"""The public API on one example: the printed controller on experiment 2."""
import pvs_verify as pv

s = pv.experiment(2).with_(controller={"variant": "printed"})
(v,) = pv.check_scenario(s, ["conv.error"])
print(v.id, v.status, v.summary)
result, V0, sides, lam = pv.trajectory_sides(s, "kinematic")
lhs, rhs = sides["ineq.22"]            # (22) as lhs <= rhs: -V(0) <= the supply integral
print(f"(22) at T = {result.t[-1]:g} s: -V(0) = {lhs[-1]:.3e}, supply = {rhs[-1]:.3e}, "
      f"holds: {bool(lhs[-1] <= rhs[-1])}")
