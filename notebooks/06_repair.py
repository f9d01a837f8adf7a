# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 6. The repair, in order: specification, structure, proof, result
#
# Notebooks 2-5 found that the paper's controller does not reach its objective with the gains
# it prints, and `pvs-verify repair` (`docs/repair.md`) searches a controller
# that does, under a stated specification. This notebook tells that repair step by step, each
# step computed here with the package's API:
#
# 1. the specification, and what the paper's controller misses of it at camera rate;
# 2. the structure: the radial $K$, why it meets the proof obligations of (19)-(24), why it
#    alone does not keep the commands within the limits, and the reference prefilter that does;
# 3. the proof of the prefiltered structure with the gains found, `kinematic.commands_bounded`
#    included;
# 4. the result on a sample of the family, against the clairvoyant ceiling, and what is not met.

# %%
import functools
import time

import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from pathlib import Path
from IPython.display import Markdown, Math, display

import pvs_verify as pv
from pvs_verify import show_figure, verdict_table

repair = pv.repair_steps                # the repair's steps (performance, obligations, ...)
spec_from, structure_base = pv.repair_spec.spec_from, pv.repair_spec.structure_base
ceiling_of, clopper_pearson = pv.ceiling.ceiling_of, pv.ceiling.clopper_pearson

started = time.perf_counter()
ROOT = Path(pv.__file__).resolve().parents[1]        # the repository: examples/ beside the package


def table(header, rows):
    """A Markdown table: ``header`` a tuple of column titles, ``rows`` tuples of cells."""
    def cells(row):                          # a | inside a cell (|v|) is not a column break
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |"

    lines = [cells(header), "|" + "---|" * len(header)]
    return Markdown("\n".join(lines + [cells(r) for r in rows]))


#: The performance requirements (``repair.REQUIREMENTS``) as a table shows them.
SHOWN = {"in view": "in view", "|xi~| settled": r"$\lvert\tilde\xi_i\rvert$ settled",
         "|v|": r"$\lvert v\rvert$", "|omega|": r"$\lvert\omega\rvert$"}


def missed_names(names):
    """Requirements missed, as a table cell."""
    return ", ".join(SHOWN[n] for n in names)


def interval(k, n):
    """k of n as a percentage with its 95 % Clopper-Pearson interval, in words."""
    low, high = clopper_pearson(k, n)
    return f"{100 * k / n:.1f} % ({k} of {n}; 95 % interval {100 * low:.1f}-{100 * high:.1f} %)"


# %% [markdown]
# ## Step 1: the specification, and why the paper's controller fails it
# The repair's specification has a default for every key (`pv.load_spec(None)`). Its
# performance part asks, on experiments 1-3 run **at camera rate** (camera frames at a fixed
# rate with Gaussian pixel noise, control at a lower rate with a zero-order hold, the
# alpha-beta estimate of the target's velocity, the Pioneer 3-DX dynamics and its own command
# limits), that the target stay in view, that every $|\tilde\xi_i|$ stay within a bound from a
# settling time on, and that the commands stay within $|v| \le v_{max}$,
# $|\omega| \le \omega_{max}$; and, on a seeded sweep of random scenarios of the family, that
# this hold on a share of them:

# %%
spec = pv.load_spec(None)
p, r = spec.performance, spec.robustness
display(table(("requirement", "value"), [
    ("camera, control", f"{p.camera_fps:g} fps, {p.control_hz:g} Hz (zero-order hold)"),
    ("pixel noise", f"{p.noise_px:g} px (Gaussian; seed {p.seed} on the experiments, a stream "
                    "of its own for each scenario of the family)"),
    ("feature error", f"every $\\lvert\\tilde\\xi_i\\rvert \\le$ {p.error_px:g} px "
                      f"from t = {p.settle_s:g} s"),
    ("commands", f"$\\lvert v\\rvert \\le$ {p.max_v:g} m/s, "
                 f"$\\lvert\\omega\\rvert \\le$ {p.max_omega:g} rad/s"),
    ("experiments", ", ".join(map(str, p.experiments))),
    ("family", f"met on at least {100 * r.share:g} % of {r.n} random scenarios (seed {r.seed})")]))

# %% [markdown]
# The paper's controller (`proof`: $\nu_{\tilde\xi} = J^T K(\tilde\xi)\tilde\xi$ with $K$ of
# (55), the paper's gains) on experiments 1-3 at that rate
# (`repair.at_camera_rate`, judged by `repair.performance` on the true features):

# %%
paper = pv.Scenario()                                  # the paper's controller and gains


def performance_rows(s):
    """One row per experiment: how the run ended and the four requirements, in numbers."""
    rows = []
    for n, run in repair.experiments_performance(s, p).items():
        missed = run.missed(p)
        rows.append((n, f"{run.message} at t = {run.t_end:.1f} s", f"{run.settle_error:.1f}",
                     f"{run.max_v:.3f}", f"{run.max_omega:.3f}",
                     "met" if run.met else "**missed**: " + missed_names(missed)))
    return rows


HEADER = ("experiment", "end of the run",
          "largest $\\lvert\\tilde\\xi_i\\rvert$ after settling [px]",
          "largest $\\lvert v\\rvert$ [m/s]", "largest $\\lvert\\omega\\rvert$ [rad/s]", "spec")
display(table(HEADER, performance_rows(paper)))

# %% [markdown]
# The commands stay well inside the limits: what the paper's controller misses is the error. Its
# $K$ of (55) divides the gains by the size of the error it acts on (notebook 5), so far from
# the goal it barely acts: the bearing error left after settling is tens of times the 5 px the
# specification allows, and in experiment 1 the target leaves the field of view.
#
# ## Step 2: the structure
# ### The radial $K$ and the four proof obligations
# The structure `radial` (`pv.STRUCTURES["radial"]`, also `examples/radial_controller.toml`)
# makes $K$ a function of one weighted norm of $\tilde\xi$, with the passive output
# $\nu_{\tilde\xi} = J^T K \tilde\xi$ of (21) and the law (23) of the paper:

# %%
radial_structure = pv.from_dict({"controller": pv.STRUCTURES["radial"]})
K = pv.controller_matrices(radial_structure).K       # the structure's K, its gains as symbols
display(Math(r"K(\tilde\xi) = " + sp.latex(K)))

# %% [markdown]
# $K$ is diagonal and positive, and each entry depends on $\tilde\xi$ only through
# $q = (\tilde\xi_1/s_1)^2 + (\tilde\xi_2/s_2)^2$, so $\eta^T K(\eta)\,d\eta$ is the exact form
# $\tfrac12 k_1 (a_1 + q)^{-3/2} dq$: that is what the obligations ask of (19)-(24), decided
# symbolically for the structure and again for a controller's own gains
# (`repair.obligations`, the claims of `pvs-verify symbolic --variant`):
#
# - `kinematic.storage`: (19) is a storage function, positive definite and independent of the
#   path;
# - `kinematic.passivity_identity`: $\tilde\xi^T K\dot{\tilde\xi} = \nu_{\tilde\xi}^T(\mu +
#   J^{-1}J_T v_T)$, so (22) holds;
# - `kinematic.v_bounded`: $\nu_{\tilde\xi}$ is bounded over all features;
# - `kinematic.closed_loop`: with $\mu = \mu_{ref}$ and exact $v_T$ the loop (24) is strictly
#   input passive.
#
# With the gains the default repair of `radial` finds (docs/repair.md:
# $k_1 = 8.062$, $a_1 = 284.8$, $s_1 = 26.69$ px, $s_2 = 17.23$ px, $K_{c,1} = 5.457$,
# $l_v = 0.01142$, $k_v = 0.003858$), the four pass; the fifth row asks, as the prefiltered
# structure will, whether the commands of (30) stay within the limits over the family's stated
# ranges:

# %%
base = structure_base(spec)                            # radial on the paper's defaults
c0 = base.controller
radial = base.with_(name="radial, the default repair's gains", controller={
    "gains": {**c0.gains, "k1": 8.062, "a1": 284.8, "s1": 26.69, "s2": 17.23},
    "Kc": (5.457, c0.Kc[1]), "compensation": {**c0.compensation, "l_v": 0.01142,
                                              "k_v": 0.003858}})
with_commands = spec.with_(proof={"claims": (*spec.proof.claims, "kinematic.commands_bounded")})
display(verdict_table(repair.obligations(radial, with_commands.proof, p)))

# %% [markdown]
# ### Why radial alone is not enough
# The obligations say nothing of how large the commands are. The compensation (30),
# $\mu_r = H\dot\mu_{ref} + C(\mu)\mu_{ref} + F(\mu)\mu_{ref} - T(\tilde\mu)$, adds the
# acceleration term $H\dot\mu_{ref}$ to the reference of (23), and $\mu_{ref}$ holds the whole
# feed-forward $J^{-1}J_T v_T$: neither is bounded by construction, and the counterexample
# above is a point of the stated ranges where $|v_r|$ exceeds the limit. On the family the
# repair finds it at the start of the runs (docs/repair.md: 55 of its 1,000 scenarios exceed
# $|v|$, in the first second). Here the first scenario of the repair's confirmation sweep
# (`pv.random_scenario` with the gains held fixed, seed 0) whose run misses $|v|$ with these
# gains, and at the largest $|v_r|$ the two parts of it, $v_{ref}$ and the acceleration term:

# %%
def family(s, n):
    """Scenarios 0..n-1 of the confirmation sweep around ``s`` (its gains held fixed)."""
    return [pv.random_scenario(s, r.seed, i, fixed_gains=True) for i in range(n)]


first_miss = next(i for i, s in enumerate(family(radial, 200)) if "|v|" in repair.performance(
    repair.at_camera_rate(s, p, draw=(r.seed, i)), p).missed(p))
scene = repair.at_camera_rate(pv.random_scenario(radial, r.seed, first_miss, fixed_gains=True), p,
                              draw=(r.seed, first_miss))
run = pv.simulate(scene, compiled=True)
theta = pv.numbers.PIONEER_PARAMETERS[scene.robot.parameters]
H = sp.Matrix(pv.paper.H_29).subs(dict(zip(pv.symbols.th, theta)))
H_mu_ref_dot = run.signals["mu_ref_dot"] @ np.array(H, dtype=float).T
peak = int(np.argmax(np.abs(run.signals["mu_r"][:, 0])))
t0 = scene.target
display(Math(
    rf"\text{{{scene.name}: target at }}({t0.position[0]:.2f}, {t0.position[1]:.2f})\ \mathrm{{m}}"
    rf"\text{{, moving at }}({t0.velocity[0]:.3f}, {t0.velocity[1]:.3f})\ \mathrm{{m/s}};\quad"
    rf"|v_r| = {abs(run.signals['mu_r'][peak, 0]):.3f}\ \mathrm{{m/s}} > {p.max_v:g}"
    rf"\text{{ at }} t = {run.t[peak]:.2f}\ \mathrm{{s}}:\ v_{{ref}} = "
    rf"{run.signals['mu_ref'][peak, 0]:.3f},\ (H\dot\mu_{{ref}})_1 = {H_mu_ref_dot[peak, 0]:.3f}"
    r"\ \mathrm{m/s}"))

# %% [markdown]
# ### The reference prefilter
# The structure `radial_prefiltered` keeps the radial $K$ and puts a **reference prefilter**
# between (23) and (30): at each control step $k$ of period $T$,
#
# $$\mu_f[k] = \mu_f[k-1] + \operatorname{clip}\big(\operatorname{sat}(\mu_{ref}[k]) -
# \mu_f[k-1], \pm a T\big),$$
#
# componentwise, and (30) tracks $\mu_f$ instead of $\mu_{ref}$:
# $\mu_r = H\dot\mu_f + C(\mu)\mu_f + F(\mu)\mu_f - T(\mu - \mu_f)$. The whole of $\mu_{ref}$
# is filtered, the feed-forward included. The rate (30) takes is the law's own
# $\dot\mu_{ref}$ clipped to $[-a, a]$ where a component passes unchanged, and the finite
# difference $(\mu_f[k] - \mu_f[k-1])/T$ where the prefilter acts, so that both
# $|\mu_f|$ and $|\dot\mu_f|$ are bounded at every step by construction. Its four bounds are
# fixed by the structure:

# %%
pf = pv.STRUCTURES["radial_prefiltered"]
display(table(("bound of the prefilter", "value"), [
    ("$\\lvert v_f\\rvert$ (saturation)", f"{pf['prefilter_v']:g} m/s"),
    ("$\\lvert\\omega_f\\rvert$ (saturation)", f"{pf['prefilter_omega']:g} rad/s"),
    ("$\\lvert\\dot v_f\\rvert$ (rate)", f"{pf['prefilter_a_v']:g} m/s²"),
    ("$\\lvert\\dot\\omega_f\\rvert$ (rate)", f"{pf['prefilter_a_omega']:g} rad/s²")]))

# %% [markdown]
# The same scenario with the same radial gains, the prefilter off and on: without it $v_r$
# follows $v_{ref}$ plus the acceleration term and passes the limit in the first second; with
# it $v_f$ rises at the rate bound and $v_r$ stays within the limit.

# %%
prefiltered_scene = scene.with_(controller={k: pf[k] for k in pf if k.startswith("prefilter_")})
filtered = pv.simulate(prefiltered_scene, compiled=True)
fig, ax = plt.subplots(2, 1, figsize=(7.5, 5), sharex=True, layout="constrained")
for k, (name, unit, limit) in enumerate((("v", "m/s", p.max_v),
                                         (r"\omega", "rad/s", p.max_omega))):
    ax[k].plot(run.t, run.signals["mu_r"][:, k], label=f"${name}_r$, prefilter off")
    ax[k].plot(run.t, run.signals["mu_ref"][:, k], "--",
               label=f"${name}_{{ref}}$ of (23), prefilter off")
    ax[k].plot(filtered.t, filtered.signals["mu_r"][:, k], label=f"${name}_r$, prefilter on")
    ax[k].plot(filtered.t, filtered.signals["mu_f"][:, k], ":", label=f"${name}_f$, prefilter on")
    for sign in (-1, 1):
        ax[k].axhline(sign * limit, color="k", lw=0.8)
    ax[k].set_ylabel(f"${name}$ [{unit}]")
    ax[k].legend(fontsize=7, ncol=2)
ax[0].set_xlim(0, 5)
ax[1].set_xlabel("t [s]")
ax[0].set_title(f"{scene.name}, radial gains of the default repair; black: the spec's limits")
largest = [float(np.abs(x.signals["mu_r"][:, 0]).max()) for x in (run, filtered)]
show_figure(fig, alt=f"The commands v and omega over the first 5 s of scenario {scene.name} with "
            f"the radial gains of the default repair: without the prefilter v_r reaches "
            f"{largest[0]:.2f} m/s, beyond the {p.max_v:g} m/s limit, in the first second; with "
            f"the prefilter v_f rises at its rate bound and v_r stays at most "
            f"{largest[1]:.2f} m/s.")

# %% [markdown]
# ## Step 3: the proof of the prefiltered structure
# For `radial_prefiltered` the repair's proof obligations are the four above and
# `kinematic.commands_bounded`. With the prefilter the reference (30) tracks is bounded,
# $|\mu_f| \le$ the saturation and $|\dot\mu_f| \le$ the rate, and the claim bounds $|\mu_r|$
# of (30) exactly (interval arithmetic in rationals over (30) as `derivations/dynamics.py`
# derives it, on a box of measured speeds that the dynamics (29) cannot leave under commands so
# bounded, the $\tanh$ of (32) bounded by 1). The gains of the default search of this structure
# are in `examples/repaired_prefiltered.toml` (the repair's `repaired.toml`); their
# obligations, the bound against the limits:

# %%
found = pv.load_scenario(str(ROOT / "examples" / "repaired_prefiltered.toml"))
prefiltered_spec = spec_from({"structure": {"controller": "radial_prefiltered"}})
cf = found.controller
display(Math(rf"\text{{{cf.label}: }} k_1 = {cf.gains['k1']:.4g},\ a_1 = {cf.gains['a1']:.4g},\ "
             rf"s_1 = {cf.gains['s1']:.4g}\ \mathrm{{px}},\ s_2 = {cf.gains['s2']:.4g}\ "
             rf"\mathrm{{px}},\ K_{{c,1}} = {cf.Kc[0]:.4g},\ l_v = {cf.compensation['l_v']:.4g},"
             rf"\ k_v = {cf.compensation['k_v']:.4g}"))
proof = repair.obligations(found, prefiltered_spec.proof, prefiltered_spec.performance)
bounded = [v for v in proof if v.id == "kinematic.commands_bounded"]
display(verdict_table([v for v in proof if v not in bounded]))
display(verdict_table(bounded, details=("bound", "spec", "prefilter", "speeds")))

# %% [markdown]
# What the prefilter changes in the argument. The $L_2$ part of the paper treats
# $w = \tilde\mu + J^{-1}J_T\tilde v_T$ of (45), $\tilde\mu = \mu - \mu_{ref}$, as a
# disturbance. With the prefilter the dynamic part makes $\mu - \mu_f$ small instead, so
#
# $$w = (\mu - \mu_f) + e_f + J^{-1}J_T\tilde v_T,\qquad e_f = \mu_f - \mu_{ref}:$$
#
# the prefilter's error is one more term of the disturbance. (45)-(54) hold for any $w$; what
# changes is how large $w$ is: $e_f = 0$ where the prefilter passes $\mu_{ref}$ unchanged, and
# otherwise it is what the saturation or the rate limit takes off. The numeric inequalities of
# the repair's confirmation are judged on the continuous loop without the prefilter (it is a
# part of the sampled loop only), so they say nothing of $e_f$; the prefiltered loop is judged
# by the sampled runs below and by the bound on its commands above
# (`docs/claims/robustness.md`).

# %% [markdown]
# ## Step 4: the result on the family, against the ceiling
# On the experiments both controllers meet the specification:

# %%
display(Markdown("**radial, the default repair's gains**"))
display(table(HEADER, performance_rows(radial)))
display(Markdown("**radial_prefiltered, the gains found**"))
display(table(HEADER, performance_rows(found)))

# %% [markdown]
# The family decides. A seeded sample: the first scenarios of the repair's confirmation sweep
# (seed 0, the same poses and target paths for both, each controller's gains held fixed, as
# the confirmation runs them), each at camera rate, judged on the same requirements:

# %%
SAMPLE = 200
t = time.perf_counter()
runs = {label: [repair.performance(repair.at_camera_rate(s, p, draw=(r.seed, i)), p)
                for i, s in enumerate(family(c, SAMPLE))]
        for label, c in (("radial", radial), ("radial_prefiltered", found))}
elapsed = time.perf_counter() - t
rows = []
for label, rs in runs.items():
    held = sum(x.met for x in rs)
    missed = {name: sum(name in x.missed(p) for x in rs) for name in repair.REQUIREMENTS}
    rows.append((label, interval(held, SAMPLE),
                 ", ".join(f"{SHOWN[name]} on {k}" for name, k in missed.items() if k)
                 or "none"))
display(table(("structure", "performance met", "missed"), rows))
display(Markdown(f"{2 * SAMPLE} sampled runs in {elapsed:.1f} s."))

# %% [markdown]
# The scenarios of the sample that `radial_prefiltered` misses, each run again to see where its
# error passes the bound: the target's start and motion, the error at the settling time, and
# the largest error after it with its time.

# %%
missed_rows = []
for i, x in enumerate(runs["radial_prefiltered"]):
    if x.met:
        continue
    s = repair.at_camera_rate(pv.random_scenario(found, r.seed, i, fixed_gains=True), p,
                              draw=(r.seed, i))
    one = pv.simulate(s, compiled=True)
    err = np.abs(one.signals["xi_tilde"]).max(axis=1)
    late = one.t >= p.settle_s
    worst = int(np.flatnonzero(late)[np.argmax(err[late])])
    tg = s.target
    missed_rows.append((s.name, f"{np.hypot(*tg.position):.2f}",
                        f"{np.hypot(*tg.velocity):.3f}", f"{tg.amplitude:.2f}, {tg.period:.1f}",
                        f"{err[np.flatnonzero(late)[0]]:.2f}", f"{err[worst]:.2f}",
                        f"{one.t[worst]:.2f}", missed_names(x.missed(p))))
display(table(("scenario", "target distance [m]", "target speed [m/s]",
               "sinusoid amplitude [m], period [s]", f"error at {p.settle_s:g} s [px]",
               "largest error after it [px]", "at t [s]", "missed"), missed_rows))
slow = sum(float(row[4]) > p.error_px for row in missed_rows)
display(Markdown(f"{len(missed_rows) - slow} of the {len(missed_rows)} misses peak past "
                 f"{p.error_px:g} px after settling; {slow} are not settled at {p.settle_s:g} s."))

# %%
fig, ax = plt.subplots(1, 2, figsize=(9, 3.8), sharex=True, sharey=True, layout="constrained")
for k, (label, rs) in enumerate(runs.items()):
    v = np.array([x.max_v for x in rs])
    e = np.array([x.settle_error if np.isfinite(x.settle_error) else np.nan for x in rs])
    bad = np.array([not x.met for x in rs])
    ax[k].scatter(e[~bad], v[~bad], s=10, label="met")
    ax[k].scatter(e[bad], v[bad], s=18, marker="x", color="C3", label="missed")
    ax[k].axhline(p.max_v, color="k", lw=0.8)
    ax[k].axvline(p.error_px, color="k", lw=0.8)
    ax[k].set_xscale("log")           # an unsettled run lies decades past the bound
    ax[k].set_xticks([2, 5, 10, 20, 50, 100], ["2", "5", "10", "20", "50", "100"])
    ax[k].minorticks_off()
    ax[k].set_title(label)
    ax[k].set_xlabel(rf"largest $|\tilde\xi_i|$ after {p.settle_s:g} s [px, log scale]")
    ax[k].legend(fontsize=8)
ax[0].set_ylabel(r"largest $|v|$ [m/s]")
ax[1].set_ylabel(r"largest $|v|$ [m/s]")
counts = {label: (sum(x.max_v > p.max_v for x in rs), sum(x.settle_error > p.error_px for x in rs))
          for label, rs in runs.items()}
show_figure(fig, alt=f"Per scenario of the first {SAMPLE} of the confirmation sweep, the largest "
            f"|v| against the largest feature error after {p.settle_s:g} s, with the limits "
            f"{p.max_v:g} m/s and {p.error_px:g} px as black lines: radial exceeds |v| on "
            f"{counts['radial'][0]} and the error bound on {counts['radial'][1]}; "
            f"radial_prefiltered exceeds |v| on {counts['radial_prefiltered'][0]} and the "
            f"error bound on {counts['radial_prefiltered'][1]}.")

# %% [markdown]
# ### The ceiling
# Whether the limits themselves rule out 99 %: for each scenario of a sample, one
# optimal-control problem asks whether *any* sequence of commands, held over each control
# period and within the limits, meets the specification with the target's whole motion known
# in advance (a clairvoyant bound; `ceiling_of`, IPOPT, the solution re-run with cvodes). The
# repair decides it on the first 100 scenarios of its confirmation sweep, 3-10 s each by the load;
# here, to keep the notebook short, on the first few:

# %%
small = spec.with_(robustness={"n": 2}).robustness
t = time.perf_counter()
ceiling = ceiling_of(found, p, small, functools.partial(repair.at_camera_rate, p=p), workers=2)
display(Markdown(f"{ceiling.describe()} (in {time.perf_counter() - t:.1f} s; kept in the cache, "
                 "so a second execution takes it from there)."))

# %% [markdown]
# ## What is met, and what is not
# Shown above: the paper's controller misses the settling on all three experiments (and loses
# the target in experiment 1); the radial structure meets the four obligations, and with the
# default repair's gains the experiments, but not `kinematic.commands_bounded`, and on the
# family it exceeds $|v|$ at the start of some runs; the prefilter bounds the commands by
# construction (`kinematic.commands_bounded` passes with the gains found, its bound within the
# limits), and on the sample above no run of `radial_prefiltered` exceeds $|v|$ or $|\omega|$.
#
# Not met, as the repair measures it on the whole confirmation sweep (docs/repair.md, 1,000
# scenarios, the gains of `examples/repaired_prefiltered.toml`, each scenario with its own
# pixel-noise stream): the performance holds on **94.0 %** of the family
# (95 % interval 92.3-95.4 %), **below the 99 %** the specification asks. What binds there is the settling:
# 60 scenarios have $|\tilde\xi|$ above 5 px after 15 s, and none exceeds the command limits.
# The misses of the sample above are listed in the table: the error at the settling time and
# the largest after it show whether a run is slow (not settled at 15 s) or peaks later, past
# the bound, after settling. Looked at while one noise sequence still served every run of the
# family, with the earlier gains, the misses were all late peaks, and the same without the
# prefilter: the gains' sensitivity to the noise and to the target's motion, not the
# prefilter's doing. That one sequence was a lucky one (the earlier gains met 97.3 % with it,
# 93.4 % with a stream per scenario).
#
# The limits do not rule 99 % out: the repair's own ceiling, on its sample of the first 100
# scenarios of the confirmation sweep, finds all 100 feasible (95 % interval 96.4-100 %; the
# `ceiling` line of the default run in docs/repair.md). The samples of this notebook are
# smaller, so their intervals are wider: they show the repair's measurement on a part of the
# family, they do not replace it.

# %%
display(Markdown(f"This notebook's computations took {time.perf_counter() - started:.0f} s."))
