"""Networks and Lightning modules of the endovascular family (action probability estimator,
force-mode recogniser)."""
