"""surgforce datasets: everything up to a batch (store, simulators, importers, windowing)."""

SURGFORCE_PACKAGE = "datasets"
