"""Scheduling hints of the crosswind stages for the local process pool (:mod:`gustcli.pipeline.executors`).

Not imported by the stage code, so no code hash includes it: it decides in which prepared process an instance
runs, never what it computes.
"""

__all__ = ["PRELOAD"]

#: What the stages import when they run (inside their functions): a pool's forkserver imports it once, so the
#: workers forked from it do not each pay it on their first instance (measured on the first acquire block of a
#: worker: 5.6 s under cProfile against 1.3 s for the next one, 3.2 s of it imports; python-control brings
#: scipy.signal and matplotlib).
PRELOAD = ("numpy", "scipy.linalg", "scipy.signal", "control", "numba", "pandas", "pyarrow.parquet",
           "gustcli.campaigns.crosswind.rig", "gustcli.ident.api")
