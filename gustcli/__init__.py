"""gustcli: from wind-tunnel campaigns to gust-alleviation controllers and reports.

The numerical core (``ident``, ``uncertainty``, ``synth``, ``estim``, ``sim``,
``evaluate``, ``plants``, ``rigs``) takes and returns arrays and
``control.StateSpace`` objects and does no I/O.  ``stages`` adapts the core to
artefacts, ``pipeline`` runs stages as a cached DAG, ``cli`` is the command line.
"""

__all__ = ["__version__"]
__version__ = "0.1.0"
