"""Dask worker preload for the cross-host tests: forbid (and log) any file access under given directories.

Loaded by ``dask worker --preload tests/func/dask_audit_preload.py`` with

* ``GUSTCLI_TEST_FORBID`` -- directories (``os.pathsep``-separated) the worker must never open, list, create or
  lock anything in (the client's cache and project);
* ``GUSTCLI_TEST_AUDIT_LOG`` -- a file (outside them) where every violation is appended, one line each.

The audit hook (PEP 578) sees every ``open`` (``builtins.open``, ``io.open``, ``os.open``, hence numpy, pandas and
pyarrow file reads), directory listings and the file-system mutations; an offending call raises PermissionError
*and* is logged, so a stage that swallowed the error is still caught by the test reading the log.
"""

import os
import sys

_FORBID = [os.path.realpath(p) for p in os.environ.get("GUSTCLI_TEST_FORBID", "").split(os.pathsep) if p]
_LOG_FD = os.open(os.environ["GUSTCLI_TEST_AUDIT_LOG"], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
_EVENTS = {"open", "os.listdir", "os.scandir", "os.mkdir", "os.remove", "os.rename", "os.rmdir", "os.chdir",
           "os.chmod", "os.utime", "os.symlink", "os.link", "os.truncate", "shutil.copyfile", "shutil.rmtree"}
_busy = False


def _forbidden(path):
    p = os.path.realpath(os.fsdecode(path))
    return any(p == f or p.startswith(f + os.sep) for f in _FORBID)


def _hook(event, args):
    global _busy
    if _busy or event not in _EVENTS or not args or not isinstance(args[0], (str, bytes, os.PathLike)):
        return
    _busy = True  # realpath and the log write must not re-enter
    try:
        bad = _forbidden(args[0])
        if bad:
            os.write(_LOG_FD, f"{os.getpid()} {event} {os.fsdecode(args[0])}\n".encode())
    finally:
        _busy = False
    if bad:
        raise PermissionError(f"audit: a Dask worker touched the client's files ({event} {args[0]!r})")


if _FORBID:
    sys.addaudithook(_hook)
