"""The ``opspace`` command line (``opspace --help``). Nothing imports this package; it sits
on top of ``robots``, ``osc`` and ``learning``."""
