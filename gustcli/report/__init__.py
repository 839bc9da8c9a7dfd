"""Report machinery: data model, shared figure style, figures as SVG, jinja2 rendering, metrics tables and diffs.

Import the modules directly (``from gustcli.report import ...``); nothing heavy is imported here.
"""

__all__ = []
