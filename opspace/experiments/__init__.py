"""The experiments behind ``opspace`` (orchestration, worker processes, progress bars, plots and
report tables live here, never in ``robots``, ``osc`` or ``learning``).

* :mod:`~opspace.experiments.learning` -- the one learning experiment for every robot and law;
* :mod:`~opspace.experiments.workers` -- training learners in worker processes;
* :mod:`~opspace.experiments.plots` -- the figures of a learning report.
"""
