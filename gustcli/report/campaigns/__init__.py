"""Per-campaign report builders: tables, figures and notes from a campaign's loaded artefacts.

One module per campaign (``tdt2025``, ``crosswind``, ``saccon``), each a set of pure functions:
artefact frames and arrays plus the campaign's ``[published]`` table in, report pieces out.  They
never read or write files and never import :mod:`gustcli.stages` or :mod:`gustcli.pipeline`; the
campaign's ``report`` stage loads the inputs, calls the builder and assembles the page.
"""

__all__ = []
