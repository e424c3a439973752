"""The asv suite: the figures of benchmarks/*.py tracked per commit (asv.conf.json)."""
