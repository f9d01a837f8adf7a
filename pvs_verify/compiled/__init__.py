"""C built from the model: our integrators (csrc/), the sampled loop compiled whole, generated C
(programs/) and its Cortex-M4 build."""
