"""System identification: delay scan, subspace (PO-MOESP), PEM refinement, model sets, SINDy, grey-box fits.

Import the modules directly (``from gustcli.ident import ...``); nothing heavy is imported here.
"""

__all__ = []
