"""Symbolic derivations (sympy) of the paper's models, one module per paper section.

``vision`` (Section 3), ``kinematic`` (4.1-4.3), ``dynamics`` (4.4-4.5), ``robustness`` (4.6);
``paper`` holds the printed forms, ``equality`` the symbolic-equality helper, ``claims`` the
helpers every check uses, and ``checks`` the runner (:func:`derivations.checks.run_all`)
above the sections. What they need is theirs too, so that this package imports nothing of
``pvs_verify``: ``verdict`` (the Verdict record), ``paper_numbers`` (the paper's numbers),
``controller_choices`` (Gain, Output, Variant, UserLaw), ``user_formulas`` (the reader of a
user's formulas) and ``quoting`` (a number as a message shows it).
"""
