"""`soarobot identify` held to the standard of study and simulate (issue 27): every option and the CSV are
checked before the excitation search or the plant run, and a refusal writes nothing (so a retry is not
blocked by a half-written folder); the CSV has a size limit and refuses what is no plain measurement; the
output folder is locked; model.toml escapes every name, so quotes, backslashes, ``#``, newlines and Unicode
read back as themselves; a full disk names the file."""

from __future__ import annotations

import errno
import subprocess
import sys

import numpy as np
import pytest

import soarobot.identification.run as ident_run
from soarobot.foundation import jointcsv
from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError
from soarobot.identification import data as ident_data
from soarobot.identification.output import parameter_toml
from soarobot.model.robots import chain_from_parameters, load_irb6620

IRB = load_irb6620()
N = 3000  # samples at 1 kHz: a quarter (validation) is still enough for the 10 Hz cutoff (200 trimmed at each end)


def table(n=N, dt=1e-3, q=None, tau=None):
    t = np.arange(n) * dt
    q = np.outer(np.sin(2 * np.pi * 0.5 * t), np.linspace(0.1, 0.6, 6)) if q is None else q
    tau = np.outer(np.cos(2 * np.pi * 0.5 * t) + 2, np.arange(1, 7)) if tau is None else tau
    return t, q, tau


def csv_text(t, q, tau, header=None, cell=None) -> str:
    header = header or [
        "t [s]",
        *[f"joint_{k} q [rad]" for k in range(1, 7)],
        *[f"joint_{k} tau [Nm]" for k in range(1, 7)],
    ]
    rows = [",".join(header)]
    for i in range(len(t)):
        rows.append(",".join(repr(float(x)) for x in (t[i], *q[i], *tau[i])))
    if cell is not None:  # (row, column, text) replaced
        r, c, text = cell
        parts = rows[r].split(",")
        parts[c] = text
        rows[r] = ",".join(parts)
    return "\n".join(rows) + "\n"


def still():  # the arm standing still: only gravity excited, far from full rank
    t, _, tau = table()
    return csv_text(t, np.zeros((N, 6)), tau)


BAD_CSV = {
    "rank-deficient": (still, "too little excited"),
    "too-few-after-trimming": (lambda: csv_text(*table(n=300)), "leaving fewer than the 200 needed"),
    "huge-q": (
        lambda: csv_text(*table(), cell=(5, 2, "1e101")),
        "row 6 column 3 'joint_2 q [rad]': 1e+101 is beyond ±10000",
    ),
    "zero-torque": (lambda: csv_text(*table(tau=np.zeros((N, 6)))), "is zero throughout"),
    "huge-torque": (
        lambda: csv_text(*table(), cell=(9, 7, "1e308")),
        "row 10 column 8 'joint_1 tau [Nm]': 1e+308 is beyond",
    ),
    "200-kB-field": (lambda: csv_text(*table(), cell=(3, 1, "1" * 200_000)), "not a CSV file"),
    "tiny-time-step": (lambda: csv_text(np.arange(N) * 1e-300, *table()[1:]), "shorter than 1e-06 s"),
    "duplicate-column": (
        lambda: csv_text(*table()).replace("t [s],", "t [s],joint_6 tau [Nm],", 1),
        "appears more than once",
    ),
    "underscore": (
        lambda: csv_text(*table(), cell=(4, 3, "1_000")),
        "row 5 column 4 'joint_3 q [rad]': '1_000' is not a number",
    ),
    "latin-1": (lambda: "# café\n".encode("latin-1"), "not a UTF-8 text file"),
    "nan": (lambda: csv_text(*table(), cell=(4, 3, "nan")), "not a finite number"),
}


@pytest.mark.parametrize("kind", BAD_CSV)
def test_a_bad_csv_is_one_line_and_writes_nothing(tmp_path, capsys, kind):
    make, said = BAD_CSV[kind]
    content = make()
    path, out = tmp_path / "log.csv", tmp_path / "out"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert main(["identify", "--from-csv", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err, err
    assert not out.exists()  # nothing half-written to block a retry


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    plain, marked = tmp_path / "plain.csv", tmp_path / "marked.csv"
    text = csv_text(*table())
    plain.write_text(text)
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode())
    a, b = ident_data.read_csv(plain, IRB), ident_data.read_csv(marked, IRB)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau) and np.array_equal(a.time, b.time)


def test_a_csv_has_a_size_limit(tmp_path, monkeypatch):
    path = tmp_path / "log.csv"
    path.write_text(csv_text(*table()))
    monkeypatch.setattr(jointcsv, "MAX_CSV_BYTES", 1 << 20)
    path.write_bytes(path.read_bytes() + b"#" * (1 << 20))
    with pytest.raises(SoarobotError, match="more than the 1 MiB limit"):
        ident_data.read_csv(path, IRB)


@pytest.mark.parametrize(
    "option, said",
    [
        (["--cutoff", "nan"], "--cutoff must be a finite number"),
        (["--cutoff", "0"], "--cutoff must be a number between"),
        (["--cutoff", "1e9"], "Nyquist frequency 500 Hz"),
        (["--cutoff", "0.01"], "leaving fewer than the 200"),
        (["--noise", "-1"], "--noise must be a number from 0"),
        (["--noise", "nan"], "--noise must be"),
        (["--periods", "1000000000"], "--periods must be an integer from 1 to 20"),
        (["--seed", "-1"], "--seed must be"),
        (["--torque-noise", "1e300"], "--torque-noise must be a number from 0 to 10000"),
        (["--torque-noise", "-1"], "--torque-noise must be"),
    ],
)
def test_options_are_refused_before_the_excitation_search(tmp_path, capsys, monkeypatch, option, said):
    def searched(*a, **k):
        raise AssertionError("the excitation search ran before the options were checked")

    monkeypatch.setattr(ident_run, "optimise_excitation", searched)
    monkeypatch.setattr(ident_run.pl, "wrist_excitation", searched)
    out = tmp_path / "out"
    for payload in ([], ["--payload"]):
        assert main(["identify", *payload, "--out", str(out), *option]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and said in err, err
        assert not out.exists()


def test_a_cutoff_beyond_the_csv_nyquist_is_refused_before_anything(tmp_path, capsys):
    path, out = tmp_path / "log.csv", tmp_path / "out"
    path.write_text(csv_text(*table(dt=0.01)))  # 100 Hz: Nyquist 50 Hz
    assert main(["identify", "--from-csv", str(path), "--out", str(out), "--cutoff", "60"]) == 2
    assert "Nyquist frequency 50 Hz" in capsys.readouterr().err and not out.exists()


HOLD_LOCK = """
import sys
from soarobot.foundation import runs
with runs.folder_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_identify_into_a_locked_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(["identify", "--quick", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "being written by another soarobot identify" in err, err
        assert f"process {holder.pid} holds" in err
        assert sorted(p.name for p in out.iterdir()) == [".soarobot.lock"]
    finally:
        holder.communicate("", timeout=30)


NAMES = ['j1" #', "back\\slash", "new\nline", "ünï ✓ 名", "tab\there", "del\x7f", "cr\rx", "j1"]
LINKS = ["base", "l1.dot", 'l"2', "[l3]", "l4 # x", "l5\u2028", "l6 ]"]


def test_model_toml_escapes_every_name_and_reads_back_the_same(tmp_path):
    chain = load_irb6620().replace(
        joint_names=NAMES[:6], link_names=LINKS, name='robot "q" \\ # \n x', tip_name='tip "t"'
    )
    path = tmp_path / "model.toml"
    path.write_text(parameter_toml(chain, f"{chain.name} identified\nsecond line \x0b"), encoding="utf-8")
    back = chain_from_parameters(path)
    assert list(back.joint_names) == NAMES[:6] and list(back.link_names) == LINKS
    assert back.name == chain.name and back.tip_name == chain.tip_name
    assert np.array_equal(back.masses, chain.masses) and np.allclose(back.inertias, chain.inertias, atol=0)


def test_a_full_disk_names_the_file(tmp_path):
    def full(path):
        raise OSError(errno.ENOSPC, "No space left on device")

    out = tmp_path / "out"
    with pytest.raises(SoarobotError, match=r"cannot write .*out/data\.csv: No space left on device"):
        ident_run.write_files(str(out), {"summary.txt": "x\n", "data.csv": full})
    assert not list(out.rglob("*.tmp")) and not list(out.rglob(".*csv*"))
