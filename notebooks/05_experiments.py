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
# # 5. Experiments 1-3 (Section 5), both controller variants
#
# `proof`: $\nu_{\tilde\xi} = J^T K(\tilde\xi)\tilde\xi$, the controller the proof is about;
# `printed`: (56) as printed. The paper's four kinds of figure: feature errors (Figs. 7, 11,
# 15), commands (8, 12, 16), trajectories (9, 13, 17), relative posture (10, 14, 18).
# Continuous loop with the Pioneer dynamics and exact $v_T$.

# %%
import tempfile

from IPython.display import Image, display

from pvs_verify import check_scenario, experiment, plot_run, simulate, summary, verdict_table

# %%
figures = tempfile.mkdtemp()
for number in (1, 2, 3):
    for variant in ("proof", "printed"):
        s = experiment(number).with_(controller={"variant": variant})
        result = simulate(s)
        info = summary(result)
        print(f"experiment {number}, {variant}: {info['message']} at t = {info['t_end']:.1f} s, "
              f"final error {info['final_error'][0]:.1f}, {info['final_error'][1]:.1f} px")
        display(verdict_table(check_scenario(s, ["conv.error"]), details=("certified",)))
        for path in plot_run(result, figures).values():
            display(Image(filename=path))

# %% [markdown]
# The printed controller converges in the continuous loop only: sampled at 10 Hz it diverges.

# %%
result = simulate(experiment(1).with_(controller={"variant": "printed"},
                                      simulation={"mode": "sampled"}))
print(summary(result)["message"], "at t =", result.t[-1], "s")

# %% [markdown]
# ## What we found
# With the paper's gains the proof's controller does not converge: 148-158 px of bearing error
# are left after 60 s, and in experiment 1 the target leaves the view. The printed (56)
# converges in the continuous loop, but its goal eigenvalue is about -5042 1/s, so sampled at
# the 10 Hz a camera allows it diverges.
