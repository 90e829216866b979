"""An output that exists and is not a regular file (a character or block device, a FIFO, a
socket) is refused by every command that writes, ``--force`` or not: replacing it would take
it from every other program that uses it. ``--force`` replaces regular files, and a symlink
itself (never its target). Device nodes are made with ``mknod`` in a temporary folder, where
the tests run as root; the FIFO and socket cases run everywhere.
"""

from __future__ import annotations

import os
import socket
import stat

import pytest

from plaiting.cli import main

QUICK = ["--sim-time", "0.1", "--quiet"]


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("error: ")
    return lines[0]


def _fifo(path):
    os.mkfifo(path)


def _socket(path):
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(path))
    s.close()  # the socket file stays


def _char_device(path):  # a twin of /dev/null (major 1, minor 3)
    os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))


def _block_device(path):  # a twin of /dev/loop0 (major 7, minor 0); never opened here
    os.mknod(path, stat.S_IFBLK | 0o600, os.makedev(7, 0))


ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="mknod of a device needs root")
KINDS = {
    "FIFO": (_fifo, stat.S_ISFIFO, "a FIFO"),
    "socket": (_socket, stat.S_ISSOCK, "a socket"),
    "char device": (_char_device, stat.S_ISCHR, "a character device"),
    "block device": (_block_device, stat.S_ISBLK, "a block device"),
}
PARAMS = [pytest.param(k, marks=ROOT_ONLY if "device" in k else ()) for k in KINDS]


def _commands(small_scenario, run_file, out):
    return {
        "run": ["run", str(small_scenario), "-o", str(out), *QUICK],
        "record": ["record", str(run_file), "-o", str(out)],
        "export": ["export", str(run_file), "-o", str(out)],
        "report": ["report", str(run_file), "-o", str(out)],
        "model1d --figure": ["model1d", str(small_scenario), "--vary",
                             "jbox.inlet_height_m=0.3,0.4", "--figure", str(out)],
    }


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("dev")
    (d / "small.toml").write_text(SMALL)
    assert main(["run", str(d / "small.toml"), "-o", str(d / "r.h5"), *QUICK]) == 0
    return d / "r.h5"


@pytest.mark.parametrize("kind", PARAMS)
@pytest.mark.parametrize("force", [False, True], ids=["", "--force"])
def test_special_output_is_refused_by_every_writer(small_scenario, run_file, tmp_path, capsys,
                                                   kind, force):
    make, is_kind, words = KINDS[kind]
    out = tmp_path / "out"
    make(out)
    before = os.lstat(out)
    for name, argv in _commands(small_scenario, run_file, out).items():
        rc = main(argv + (["--force"] if force else []))
        line = _one_line(capsys.readouterr().err)
        assert rc == 2, (name, line)
        assert f"output is {words}, not a regular file" in line, (name, line)
        after = os.lstat(out)
        assert is_kind(after.st_mode) and after.st_ino == before.st_ino, name
    assert sorted(os.listdir(tmp_path)) == ["out", "small.toml"]  # no .partial, no .lock


@pytest.mark.parametrize("suffix", [".partial", ".ckpt"])
def test_a_fifo_beside_the_run_file_is_refused_too(small_scenario, tmp_path, capsys, suffix):
    out = tmp_path / "r.h5"
    os.mkfifo(f"{out}{suffix}")
    assert main(["run", str(small_scenario), "-o", str(out), "--force", *QUICK]) == 2
    assert "a FIFO, not a regular file" in _one_line(capsys.readouterr().err)
    assert stat.S_ISFIFO(os.lstat(f"{out}{suffix}").st_mode) and not out.exists()


def test_python_api_refuses_a_fifo(small_scenario, tmp_path):
    import plaiting
    from plaiting.errors import InputError

    out = tmp_path / "r.h5"
    os.mkfifo(out)
    with pytest.raises(InputError, match="a FIFO"):
        plaiting.run(small_scenario, out=out, sim_time_s=0.1, force=True)
    assert stat.S_ISFIFO(os.lstat(out).st_mode)


def test_force_replaces_a_symlink_not_its_target(small_scenario, tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    out = tmp_path / "r.h5"
    out.symlink_to(target)
    assert main(["run", str(small_scenario), "-o", str(out), "--force", *QUICK]) == 0
    assert target.read_text() == "keep me"
    assert out.is_file() and not out.is_symlink()


@ROOT_ONLY
def test_force_replaces_a_symlink_to_a_device_not_the_device(small_scenario, tmp_path):
    dev = tmp_path / "null"
    _char_device(dev)
    out = tmp_path / "r.h5"
    out.symlink_to(dev)
    assert main(["run", str(small_scenario), "-o", str(out), "--force", *QUICK]) == 0
    assert stat.S_ISCHR(os.lstat(dev).st_mode)
    assert out.is_file() and not out.is_symlink()


def test_simulation_save_refuses_a_fifo(small_scenario, tmp_path):
    import plaiting
    from plaiting.errors import InputError

    out = tmp_path / "r.h5"
    os.mkfifo(out)
    sim = plaiting.Simulation(small_scenario)
    try:
        with pytest.raises(InputError, match="a FIFO"):
            sim.save(out, force=True)
    finally:
        sim.close()
    assert stat.S_ISFIFO(os.lstat(out).st_mode)
