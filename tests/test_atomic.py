"""blockflow.atomic.replacing: the file is replaced whole; a symlink at the path stays (the
file it points to is replaced), the old file's permission bits are kept."""

import os
import stat

import pytest

from blockflow.atomic import replacing


def write(path, text):
    with replacing(path) as temporary, open(temporary, "w") as handle:
        handle.write(text)


def mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


def test_a_symlink_stays_and_the_file_it_points_to_is_replaced(tmp_path):
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "gains.yaml"
    target.write_text("old")
    link = tmp_path / "gains.yaml"
    link.symlink_to(os.path.join("real", "gains.yaml"))           # a relative link
    chain = tmp_path / "chain.yaml"                                 # a link to the link
    chain.symlink_to(link)
    write(link, "new")
    assert link.is_symlink() and os.readlink(link) == os.path.join("real", "gains.yaml")
    assert target.read_text() == "new"
    write(chain, "newer")
    assert chain.is_symlink() and link.is_symlink() and target.read_text() == "newer"
    assert sorted(os.listdir(tmp_path)) == ["chain.yaml", "gains.yaml", "real"]
    assert os.listdir(tmp_path / "real") == ["gains.yaml"]          # no temporary left


def test_a_dangling_symlink_gets_the_file_it_names(tmp_path):
    link = tmp_path / "out.txt"
    link.symlink_to(tmp_path / "missing.txt")
    write(link, "made")
    assert link.is_symlink() and (tmp_path / "missing.txt").read_text() == "made"


def test_the_old_files_mode_is_kept_a_new_file_has_the_umasks(tmp_path):
    old = tmp_path / "script.sh"
    old.write_text("echo old\n")
    os.chmod(old, 0o750)
    write(old, "echo new\n")
    assert old.read_text() == "echo new\n" and mode(old) == 0o750
    os.chmod(old, 0o604)
    link = tmp_path / "link.sh"
    link.symlink_to(old)
    write(link, "echo newer\n")
    assert mode(old) == 0o604 and link.is_symlink()
    umask = os.umask(0o027)
    try:
        write(tmp_path / "new.txt", "x")
    finally:
        os.umask(umask)
    assert mode(tmp_path / "new.txt") == 0o640                       # 0o666 & ~0o027


def test_a_failed_write_leaves_the_file_and_its_link(tmp_path):
    target = tmp_path / "real.txt"
    target.write_text("old")
    os.chmod(target, 0o600)
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    with pytest.raises(RuntimeError), replacing(link) as temporary, \
            open(temporary, "w") as handle:
        handle.write("part")
        raise RuntimeError("the writer failed")
    assert link.is_symlink() and target.read_text() == "old" and mode(target) == 0o600
    assert sorted(os.listdir(tmp_path)) == ["link.txt", "real.txt"]
