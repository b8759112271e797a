"""Encodings (issue 14): a study TOML must be UTF-8. UTF-16 and UTF-32 (with or without a byte-order mark)
and binary files are refused in one line naming the file and the encoding, exit 2, nothing written; a UTF-8
byte-order mark, which Windows editors write, is accepted and the file means what it says without it."""

from __future__ import annotations

import pytest

from soarobot.foundation.checks import read_text_file
from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError
from soarobot.study import load_config

TEXT = '[run]\ncontrollers = ["ctc"]\n[[scenario]]\nname = "a"\ntrajectory = "joint-sine"\nduration = 0.5\n'

ENCODED = {
    "utf-16": (TEXT.encode("utf-16"), "is UTF-16"),
    "utf-16-be-bom": (b"\xfe\xff" + TEXT.encode("utf-16-be"), "is UTF-16"),
    "utf-16-le-no-bom": (TEXT.encode("utf-16-le"), "UTF-16 or UTF-32 without a byte-order mark"),
    "utf-32": (TEXT.encode("utf-32"), "is UTF-32"),
    "utf-32-be-no-bom": (TEXT.encode("utf-32-be"), "UTF-16 or UTF-32 without a byte-order mark"),
    "latin-1": ("# café\n".encode("latin-1") + TEXT.encode(), "is not UTF-8 text"),
    "binary": (bytes(range(256)) * 4, "binary"),
}


@pytest.mark.parametrize("kind", ENCODED)
def test_a_toml_that_is_not_utf8_is_one_clear_error(tmp_path, capsys, kind):
    data, said = ENCODED[kind]
    path = tmp_path / "study.toml"
    path.write_bytes(data)
    with pytest.raises(SoarobotError, match=said):
        load_config(path)
    out = tmp_path / "out"
    assert main(["study", "--config", str(path), "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err and str(path) in err, err
    assert not out.exists()


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    plain, marked = tmp_path / "plain.toml", tmp_path / "marked.toml"
    plain.write_bytes(TEXT.encode())
    marked.write_bytes(b"\xef\xbb\xbf" + TEXT.encode())
    a, b = load_config(plain), load_config(marked)
    assert a.scenarios == b.scenarios and a.run == b.run


def test_text_files_have_a_size_limit(tmp_path):
    path = tmp_path / "big.toml"
    path.write_bytes(b"# " + b"x" * 2000 + b"\n")
    with pytest.raises(SoarobotError, match="more than the 0 MiB limit"):
        read_text_file(path, "study configuration", max_bytes=1000)
