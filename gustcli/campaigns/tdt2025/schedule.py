"""Scheduling hints of the tdt2025 stages for the local process pool (:mod:`gustcli.pipeline.executors`).

Not imported by the stage code, so no code hash includes it: it decides which worker runs an instance, never
what the instance computes.
"""

__all__ = ["AFFINITY", "PRELOAD"]

#: The rows of one gust frequency share per-process memos: the weight-rule scans of the three estimation
#: schemes (``stages._scan_memo``), the rig's discrete plant (``rig._memo``), the open-loop reference pass
#: (``loop._open_loop_memo``) and the sniffer EKF of the frequency's record (``stages._ext_memo``).  Run by one
#: worker, each is computed once instead of once per worker (measured: ``benchmarks/probe_workers.py``).
AFFINITY = {"tdt2025.synthesize": ("freq_hz",), "tdt2025.simulate": ("freq_hz",)}

#: What the stages import when they run (inside their functions): a pool's forkserver imports it once, so the
#: workers forked from it do not each pay about 3 s of CPU for it (python-control brings matplotlib).
PRELOAD = ("numpy", "scipy.linalg", "scipy.signal", "control", "numba")
