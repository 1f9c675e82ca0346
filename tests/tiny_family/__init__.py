"""A tiny family defined entirely under tests/: it proves that a new family adds files and edits no
central list. Its recordings are a noisy nonlinear response y = g(x) sampled at 100 Hz; a fold
fits two stages, a small network (stage ``encoder``) and a ridge regression on the input and the
frozen network's output (stage ``ridge``)."""
