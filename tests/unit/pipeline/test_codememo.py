"""The stage code-hash memo (``index/code-*.json``): reused while the package's files keep their stat signatures,
recomputed after any edit, added or removed file, and never memoised for a file changed within the racy window;
one memo file per package folder.

Expected hashes come from the closure functions themselves (:func:`closure.stage_closure` + ``closure_hash``) on
the edited copy, not from the memo.
"""

import json
import os
import shutil

import pytest

from gustcli.pipeline import closure, codememo
from gustcli.stages.registry import ALWAYS_HASHED

MOD, FN = "gustcli.campaigns.demo.stages", "lowpass"


@pytest.fixture
def pkg(tmp_path, monkeypatch):
    """A copy of the package (files older than the racy window) and a counter of real hash computations."""
    dst = tmp_path / "pkg" / "gustcli"
    shutil.copytree(closure.PACKAGE_DIR, dst, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(codememo, "RACY_S", 0.0)  # the copy's ctimes are "now"; the racy rule has its own test
    calls = []
    real = codememo.compute_stage_code

    def counted(*a, **k):
        calls.append(a[:2])
        return real(*a, **k)
    monkeypatch.setattr(codememo, "compute_stage_code", counted)
    for f in (closure.stage_closure, closure.module_closure, closure.module_file, closure._parsed):
        f.cache_clear()
    yield dst, calls
    for f in (closure.stage_closure, closure.module_closure, closure.module_file, closure._parsed):
        f.cache_clear()


def _direct(dst):
    for f in (closure.stage_closure, closure.module_closure, closure.module_file, closure._parsed):
        f.cache_clear()
    return closure.closure_hash(closure.stage_closure(MOD, FN, dst) + ALWAYS_HASHED, dst)


def _memo_code(cache, dst):
    m = codememo.CodeMemo(cache, dst)
    code = m.stage_code("demo.lowpass", MOD, FN, ALWAYS_HASHED)
    m.save()
    return code


def test_memo_reused_then_invalidated_by_an_edit(tmp_path, pkg):
    dst, calls = pkg
    cache = tmp_path / "cache"
    first = _memo_code(cache, dst)
    assert first == _direct(dst) and len(calls) == 1
    assert codememo.CodeMemo(cache, dst).path.is_file() and len(list((cache / "index").glob("code-*.json"))) == 1
    assert _memo_code(cache, dst) == first and len(calls) == 1  # second process: no hashing
    # an edit of a file of the closure, same size and mtime set back: the ctime still tells
    target = dst / "campaigns" / "demo" / "stages.py"
    st = target.stat()
    target.write_bytes(target.read_bytes().replace(b"def ", b"def\t", 1))  # same size, same meaning
    os.utime(target, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert target.stat().st_size == st.st_size
    edited = _memo_code(cache, dst)
    assert len(calls) == 2 and edited == _direct(dst) and edited != first


def test_memo_invalidated_by_a_new_file_anywhere(tmp_path, pkg):
    dst, calls = pkg
    cache = tmp_path / "cache"
    first = _memo_code(cache, dst)
    (dst / "synth" / "brand_new.py").write_text("X = 1\n")
    assert _memo_code(cache, dst) == first == _direct(dst)  # not in the closure: same hash ...
    assert len(calls) == 2                                  # ... but recomputed, since a folder changed
    assert _memo_code(cache, dst) == first and len(calls) == 2  # and memoised again
    (dst / "synth" / "brand_new.py").unlink()
    _memo_code(cache, dst)
    assert len(calls) == 3


def test_memo_ignores_other_package_folder_and_corrupt_file(tmp_path, pkg):
    dst, calls = pkg
    cache = tmp_path / "cache"
    _memo_code(cache, dst)
    other = tmp_path / "other" / "gustcli"
    shutil.copytree(dst, other)
    assert _memo_code(cache, other) == _direct(other) and len(calls) == 2
    assert _memo_code(cache, dst) == _direct(dst) and len(calls) == 2  # each folder keeps its own memo file
    codememo.CodeMemo(cache, dst).path.write_text("{not json")
    assert _memo_code(cache, dst) == _direct(dst) and len(calls) == 3
    m = codememo.CodeMemo(cache, dst)  # an entry whose hash is not a SHA-256 hex string is not trusted
    doc = json.loads(m.path.read_text())
    doc["stages"]["demo.lowpass"]["code"] = 5
    m.path.write_text(json.dumps(doc))
    assert _memo_code(cache, dst) == _direct(dst) and len(calls) == 4


def test_racy_edit_is_not_memoised(tmp_path, pkg, monkeypatch):
    dst, calls = pkg
    monkeypatch.setattr(codememo, "RACY_S", 2.0)
    cache = tmp_path / "cache"
    (dst / "campaigns" / "demo" / "stages.py").write_text((dst / "campaigns" / "demo" / "stages.py").read_text()
                                                           + "\n# edited just now\n")
    a = _memo_code(cache, dst)
    b = _memo_code(cache, dst)
    assert a == b == _direct(dst) and len(calls) == 2  # changed within 2 s of hashing: hashed every time
