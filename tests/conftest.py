import matplotlib

matplotlib.use("Agg")

from hypothesis import settings  # noqa: E402

# The same examples on every run and machine: a test that fails, fails again (hypothesis would
# otherwise draw new random examples each run, and a rare ill-conditioned draw would make CI
# flaky instead of being investigated: the null-space purity identity once measured the round-off
# of a difference of two laws at one draw in three runs, until it was normalised by the operands).
settings.register_profile("opspace", derandomize=True, database=None)
settings.load_profile("opspace")
