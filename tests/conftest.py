"""Suite-wide settings: property tests are reproducible and never timed.

``derandomize`` makes hypothesis draw the same examples on every run (a failure on CI
reproduces locally), and no per-example deadline: machines are noisy, speed is measured
in benchmarks/, not asserted.
"""

from hypothesis import settings

settings.register_profile("cosim", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("cosim")
