"""Cache objects are written once; a lock whose file was replaced while waiting is taken on the new file."""

import fcntl
import hashlib
import os
import threading

import pytest

from gustcli.pipeline.cache import Cache


def test_valid_object_is_not_rewritten(tmp_path):
    """put_object: 'skipped if a valid copy exists' -- the same file (inode, mtime) stays; a corrupt or truncated
    copy is replaced by the right bytes."""
    cache = Cache(tmp_path / "c")
    data = b"artefact bytes\n" * 100
    sha = hashlib.sha256(data).hexdigest()
    p = cache.put_object(data, sha, "npz")
    st = p.stat()
    assert cache.put_object(data, sha, "npz") == p
    st2 = p.stat()
    assert (st2.st_ino, st2.st_mtime_ns) == (st.st_ino, st.st_mtime_ns)
    p.write_bytes(data[:-1] + b"X")  # same size, wrong bytes
    cache.put_object(data, sha, "npz")
    assert p.read_bytes() == data
    p.write_bytes(data[:10])  # truncated
    cache.put_object(data, sha, "npz")
    assert p.read_bytes() == data


def test_lock_file_unlinked_while_waiting_is_not_trusted(tmp_path):
    """A waiter whose lock file was unlinked (taken over and replaced) when its flock finally succeeds must lock
    the file now at the path: else a newcomer locking the path would hold the same lock at the same time."""
    cache = Cache(tmp_path / "c")
    key = "k" * 64
    p = tmp_path / "c" / "locks" / f"{key}.lock"
    p.parent.mkdir(parents=True)
    holder = os.open(p, os.O_RDWR | os.O_CREAT)
    fcntl.flock(holder, fcntl.LOCK_EX)
    waiting, inside, leave = threading.Event(), threading.Event(), threading.Event()
    seen = {}
    cache._say = lambda line: waiting.set()

    def waiter():
        try:
            with cache.lock(key, "inst", poll_s=0.01):
                seen["exists"] = p.is_file()
                if seen["exists"]:
                    fd = os.open(p, os.O_RDWR)
                    try:
                        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                        seen["newcomer_got_it"] = True
                    except BlockingIOError:
                        seen["newcomer_got_it"] = False
                    finally:
                        os.close(fd)
                inside.set()
                leave.wait(30)
        finally:
            inside.set()

    th = threading.Thread(target=waiter, daemon=True)
    th.start()
    assert waiting.wait(30), "the waiter never waited"
    os.unlink(p)  # the lock file is replaced under the waiter ...
    fcntl.flock(holder, fcntl.LOCK_UN)  # ... and the old holder lets go: the waiter's flock on the old inode succeeds
    os.close(holder)
    assert inside.wait(30)
    leave.set()
    th.join(30)
    assert seen == {"exists": True, "newcomer_got_it": False}
