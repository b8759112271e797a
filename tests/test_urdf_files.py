"""Hostile and malformed URDF files (issue 14): encodings, stated size limits, malformed structure, names that
must never become paths. Each is refused in one line naming the item, or accepted and harmless."""

import os
import time

import mujoco
import pytest
from test_core_chain import joint, link, write

import soarobot as so
from soarobot.model.chain import MAX_DEPTH, MAX_LINKS, MAX_URDF_BYTES
from soarobot.cli import main
from soarobot.recursions.export import mjcf_string

ARM = '<link name="base"/>' + link("a") + link("b") + joint("j1", "base", "a") + joint("j2", "a", "b", axis="1 0 0")
ENTITY = '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY x "evil">]><robot name="&x;">' + ARM + "</robot>"


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-16-be", "utf-32", "utf-32-le"])
def test_utf16_and_utf32_are_refused_before_any_doctype_is_read(tmp_path, encoding):
    path = tmp_path / "e.urdf"
    path.write_bytes(ENTITY.replace('version="1.0"', f'version="1.0" encoding="{encoding}"').encode(encoding))
    with pytest.raises(so.SoarobotError, match="UTF-(16|32)|NUL characters|only UTF-8"):
        so.SerialChain.from_urdf(path)
    path.write_bytes(f'<?xml version="1.0"?><robot name="t">{ARM}</robot>'.encode(encoding))
    with pytest.raises(so.SoarobotError, match="only UTF-8"):
        so.SerialChain.from_urdf(path)


def test_utf8_bom_is_read_and_its_doctype_refused(tmp_path):
    path = tmp_path / "bom.urdf"
    path.write_bytes(b"\xef\xbb\xbf" + f'<?xml version="1.0" encoding="UTF-8"?><robot name="t">{ARM}</robot>'.encode())
    assert so.SerialChain.from_urdf(path).dof == 2
    path.write_bytes(b"\xef\xbb\xbf" + ENTITY.encode())
    with pytest.raises(so.SoarobotError, match="DOCTYPE or entities"):
        so.SerialChain.from_urdf(path)
    for decl in ("ISO-8859-1", "UTF-7"):
        path.write_bytes(f'<?xml version="1.0" encoding="{decl}"?><robot name="t">{ARM}</robot>'.encode())
        with pytest.raises(so.SoarobotError, match=f"declares encoding '{decl}'; only UTF-8"):
            so.SerialChain.from_urdf(path)
    path.write_bytes(f'<robot name="t">{ARM}</robot>'.encode() + b"\xff\xfe")
    with pytest.raises(so.SoarobotError, match="not UTF-8 text"):
        so.SerialChain.from_urdf(path)


def chain_urdf(n_moving: int, n_fixed_tail: int = 0) -> str:
    parts = ['<link name="l0"/>']
    for k in range(1, n_moving + 1):
        parts.append(
            f'<link name="l{k}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
            'ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        parts.append(
            f'<joint name="j{k}" type="revolute"><parent link="l{k - 1}"/><child link="l{k}"/>'
            f'<origin xyz="0 0 0.1"/><axis xyz="{k % 2} {(k + 1) % 2} 0"/></joint>'
        )
    for k in range(n_fixed_tail):
        parts.append(
            f'<link name="t{k}"><inertial><mass value="0.01"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" '
            'ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        parts.append(
            f'<joint name="f{k}" type="fixed"><parent link="{f"t{k - 1}" if k else f"l{n_moving}"}"/>'
            f'<child link="t{k}"/><origin xyz="0 0 0.01"/></joint>'
        )
    return f'<robot name="big">{"".join(parts)}</robot>'


def test_stated_limits_are_checked_before_the_tree_is_built(tmp_path, capsys):
    big = tmp_path / "big.urdf"
    big.write_text(chain_urdf(5000))
    start = time.perf_counter()
    with pytest.raises(so.SoarobotError, match=f"5001 links, more than the {MAX_LINKS} accepted"):
        so.SerialChain.from_urdf(big)
    assert main(["validate", "--robot", str(big)]) == 2  # refused before Pinocchio's parser sees it
    assert time.perf_counter() - start < 20
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "more than the 512 accepted" in err
    deep = tmp_path / "deep.urdf"
    deep.write_text(chain_urdf(MAX_DEPTH + 10))
    with pytest.raises(so.SoarobotError, match=f"joints below the root, more than the {MAX_DEPTH} accepted"):
        so.SerialChain.from_urdf(deep)
    huge = tmp_path / "huge.urdf"
    with open(huge, "wb") as f:
        f.truncate(MAX_URDF_BYTES + 1)
    with pytest.raises(so.SoarobotError, match="more than the 10485760 accepted"):
        so.SerialChain.from_urdf(huge)


def test_long_fixed_tail_and_deepest_chain_load_and_compile(tmp_path):
    """A fixed tail far beyond Python's recursion limit is merged without recursion; a chain at the depth limit
    exports an MJCF that MuJoCo compiles (its XML nesting stays under MuJoCo's limit)."""
    tail = tmp_path / "tail.urdf"
    tail.write_text(chain_urdf(2, n_fixed_tail=MAX_DEPTH - 2))
    chain = so.SerialChain.from_urdf(tail, tip_link=f"t{MAX_DEPTH - 3}")
    assert chain.dof == 2 and len(chain.merged[2]) == MAX_DEPTH - 1
    assert chain.tip[2, 3] == pytest.approx(0.01 * (MAX_DEPTH - 2))
    deepest = tmp_path / "deepest.urdf"
    deepest.write_text(chain_urdf(MAX_DEPTH))
    chain = so.SerialChain.from_urdf(deepest)
    m = mujoco.MjModel.from_xml_string(mjcf_string(chain))
    assert m.nv == MAX_DEPTH


@pytest.mark.parametrize(
    "body, match",
    [
        (ARM + link("a"), "link 'a' is declared twice"),
        (ARM + link("c") + joint("j1", "b", "c"), "joint 'j1' is declared twice"),
        (ARM.replace('name="b"', 'name=""', 1), "a link has an empty name"),
        (ARM.replace('name="j2"', 'name="  "'), "a joint has an empty name"),
        (
            ARM.replace('<link name="base"/>', '<link name="ba&#10;se"/>').replace('link="base"', 'link="ba&#10;se"'),
            "control characters",
        ),
        (ARM.replace('<child link="b"/>', '<child link=""/>'), "joint 'j2' has no child link"),
        (ARM + link("c") + joint("j3", "c", "a"), "link 'a' is the child of two joints"),
        (
            ARM.replace('axis xyz="1 0 0"/>', 'axis xyz="1 0 0"/><mimic joint="j1" multiplier="2"/>'),
            "joint 'j2' on the chain mimics",
        ),
        (
            ARM + '<joint name="j3" type="revolute"><parent link="b"/><child link="nowhere"/></joint>',
            "joint 'j3' refers to a link 'nowhere' that does not exist",
        ),
    ],
)
def test_malformed_structure_is_refused_in_one_line(tmp_path, body, match):
    with pytest.raises(so.SoarobotError, match=match):
        so.SerialChain.from_urdf(write(tmp_path, body))


def test_mimic_joint_off_the_chain_is_locked_like_the_others(tmp_path):
    body = (
        ARM
        + link("c")
        + (
            '<joint name="jm" type="revolute"><parent link="a"/><child link="c"/>'
            '<axis xyz="0 1 0"/><mimic joint="j1"/></joint>'
        )
    )
    chain = so.SerialChain.from_urdf(write(tmp_path, body), tip_link="b")
    assert chain.welded == ("jm",)


@pytest.mark.parametrize("name", ["/tmp/soarobot-evil-abs/arm", "../../soarobot-evil-rel", "a/b\\c", "scene"])
def test_robot_names_never_become_paths(tmp_path, monkeypatch, capsys, name):
    """validate and bench write their temporary files under fixed names in a private temporary folder, so a
    robot name with slashes writes nothing anywhere."""
    import tempfile

    from soarobot.bench.suite import pinocchio_model

    work, private_tmp = tmp_path / "cwd", tmp_path / "tmp"
    work.mkdir()
    private_tmp.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(private_tmp))
    path = tmp_path / "evil.urdf"
    path.write_text(f'<robot name="{name}">{ARM}</robot>')
    chain = so.SerialChain.from_urdf(path)
    assert chain.name == name
    before = set(os.listdir(tmp_path))
    assert main(["validate", "--robot", str(path)]) == 0
    with tempfile.TemporaryDirectory() as tmp:
        pinocchio_model(chain, tmp)
        assert os.listdir(tmp) == ["robot.urdf"]
    assert not os.path.exists("/tmp/soarobot-evil-abs")
    assert not list(work.iterdir())
    assert set(os.listdir(tmp_path)) == before and not list(private_tmp.iterdir())
    capsys.readouterr()


def test_a_comment_mentioning_doctype_is_read_and_a_real_doctype_refused(tmp_path):
    body = (
        '<link name="base"/><link name="a"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" '
        'ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="j1" type="revolute"><parent link="base"/>'
        '<child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )
    ok = tmp_path / "ok.urdf"
    ok.write_text(
        f'<?xml version="1.0"?>\n<!-- generated; no <!DOCTYPE needed -->\n<robot name="r">{body}'
        '<!-- <!ENTITY x "y"> --></robot>'
    )
    assert so.SerialChain.from_urdf(ok).dof == 1
    for text in (
        f'<!DOCTYPE robot>\n<robot name="r">{body}</robot>',
        f'<!-- a note --><!DOCTYPE robot [<!ENTITY e "x">]>\n<robot name="r">{body}</robot>',
    ):
        bad = tmp_path / "bad.urdf"
        bad.write_text(text)
        with pytest.raises(so.SoarobotError, match="declares a DOCTYPE or entities"):
            so.SerialChain.from_urdf(bad)


def test_inspect_escapes_control_and_bidirectional_characters(tmp_path, capsys):
    """A link name with U+009B (CSI, a C1 control) and U+202E (right-to-left override) is shown escaped."""
    from soarobot.cli import main

    name = "arm\u009b2J\u202eevil"
    path = tmp_path / "r.urdf"
    path.write_text(
        f'<robot name="r"><link name="base"/><link name="{name}"><inertial><mass value="1"/>'
        '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        f'<joint name="j1" type="revolute"><parent link="base"/><child link="{name}"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        encoding="utf-8",
    )
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "\u009b" not in out and "\u202e" not in out
    assert "arm\\x9b2J\\u202eevil" in out
