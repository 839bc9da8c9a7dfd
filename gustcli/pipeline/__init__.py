"""The cached DAG: campaign files, stage instances, content-addressed cache, executors, status, publishing.

Import the modules directly (``from gustcli.pipeline import ...``); nothing heavy is imported here.
"""

__all__ = []
