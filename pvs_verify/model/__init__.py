"""What a scenario is: the valid ranges, the typed choices (the compiled integrators' table
too), the scenario (its fields carrying their rules) and repair-spec files,
the formulas as casadi Functions, the closed loop, the table of numeric claims, the
experiments."""
