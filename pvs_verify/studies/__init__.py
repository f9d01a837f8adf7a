"""What a command computes: the default run, random sweeps and search, the repair, the HTML
report."""
