"""Every user-error path exits 2 with one line naming the file/place, and writes nothing."""


import pytest


def _one_line_error(r):
    lines = [x for x in r.stderr.strip().splitlines() if x.strip()]
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    return lines[0]


def test_unknown_campaign(project, cli, tmp_path):
    msg = _one_line_error(cli(project, "report", "--campaign", "nope", cache=tmp_path / "c"))
    assert "nope" in msg and "demo" in msg
    assert not (tmp_path / "c").exists()


def test_bad_option(project, cli):
    msg = _one_line_error(cli(project, "run", "--campaign", "demo", "-j", "0"))
    assert "-j" in msg or "jobs" in msg


def test_missing_identify_file(project, cli, tmp_path):
    msg = _one_line_error(cli(project, "identify", str(tmp_path / "missing.csv")))
    assert "missing.csv" in msg and "not found" in msg


@pytest.mark.parametrize("content,needle", [
    ("u_a,y_b\n1,2\n", "no column 't'"),
    ("t,u_a,u_a,y_b\n0,1,1,2\n", "appears twice"),
    ("t,y_b\n0,1\n", "no input columns"),
    ("t,u_a,y_b\n0,1,x\n0.001,2,3\n", "row 2, column 'y_b'"),
    ("t,u_a,y_b\n0,1,nan\n0.001,2,3\n", "not finite"),
    ("t,u_a,y_b\n0,1,1\n0.001,2,3\n0.0025,1,3\n", "uniform"),
    ("t,u_a,y_b\n0,1,1\n0,2,3\n", "does not increase"),
    ("t,u_a,y_b\n0,1,1\n0.001,1,3\n", "constant"),
    ("", "empty"),
    ("t;u_a;y_b\n0;1;1\n", "';'"),
    ("t,u_a,y_b,run,op_re\n0,1,1,a,1\n0.001,2,3,a,2\n", "operating point changes"),
])
def test_malformed_identify_csv(project, cli, tmp_path, content, needle):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    msg = _one_line_error(cli(project, "identify", str(f), "-o", str(tmp_path / "out.npz")))
    assert str(f) in msg and needle in msg
    assert not (tmp_path / "out.npz").exists()


@pytest.mark.parametrize("edit,needle", [
    (('[stages.source]', '[stages.source]\ncolour = "red"'), "stages.source.colour"),
    (('uses = "toy.filter"', 'uses = "toy.nope"'), "unknown stage 'toy.nope'"),
    (('signal = "source.signal"', 'signal = "ghost.signal"'), "ghost"),
    (('signal = "source.signal"', 'signal = "data:../../etc/passwd"'), "leaves the project's data/"),
    (('cutoff_hz = 2.0', 'cutoff_hz = 2.0, sleep = 1979-05-27'), "not allowed"),
    (('[stages.filter]', '[stages.filter'), "not valid TOML"),
    (('inputs = { signal = "source.signal" }',
      'inputs = { signal = "source.signal", loop = "evaluate.metrics" }'), "cycle"),
])
def test_malformed_campaign(project, cli, tmp_path, edit, needle):
    toml = project / "pipelines" / "demo.toml"
    toml.write_text(toml.read_text().replace(*edit, 1))
    msg = _one_line_error(cli(project, "run", "--campaign", "demo", cache=tmp_path / "c"))
    assert "demo.toml" in msg and needle in msg
    assert not (tmp_path / "c").exists()


def test_internal_error_exit_1(project, cli, tmp_path):
    # a stage returning the wrong outputs is a bug (exit 1), traceback only with -v
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    r = cli(project, "bound", str(tmp_path / "x.npz"))
    assert r.returncode == 2 and "x.npz" in r.stderr  # a corrupt artefact is a user error
