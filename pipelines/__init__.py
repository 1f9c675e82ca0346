"""surgforce pipelines: protocols, fold loop, metrics, tracking, statistics, tables."""
