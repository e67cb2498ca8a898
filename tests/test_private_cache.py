"""The compiled-code cache lives only in folders of the user's that nobody else can write
(rfpt._jit_cache): rfpt's own ones at mode 0700 (a loose one tightened or re-created), a folder
the user names never changed (refused if others can write it), another account's refused."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from rfpt._jit_cache import cache_dir, private_folder

OTHER_UID = 4242  # an account that is not this process's


def _mode(path) -> int:
    return stat.S_IMODE(os.lstat(path).st_mode)


def test_a_missing_folder_is_created_private(tmp_path):
    folder, why = private_folder(tmp_path / "a" / "cache")
    assert why == "" and folder == tmp_path / "a" / "cache"
    assert _mode(folder) == 0o700 and os.lstat(folder).st_uid == os.geteuid()


def test_the_users_loose_folder_is_tightened_and_one_others_could_write_is_emptied(tmp_path):
    readable = tmp_path / "readable"
    readable.mkdir(mode=0o755)
    os.chmod(readable, 0o755)
    (readable / "index.nbi").write_bytes(b"kept: nobody else could write here")
    folder, why = private_folder(readable)
    assert why == "" and _mode(folder) == 0o700 and (readable / "index.nbi").exists()
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o1777)  # like /tmp: anyone could have planted a pickle
    (shared / "planted.nbi").write_bytes(b"cos\nsystem\n(S'touch pwned'\ntR.")
    folder, why = private_folder(shared)
    assert why == "" and _mode(folder) == 0o700 and os.listdir(folder) == []


def test_a_folder_the_user_names_is_never_changed_and_refused_if_others_can_write(tmp_path):
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o1777)
    (shared / "theirs.txt").write_text("not rfpt's to delete")
    assert private_folder(shared, own=False) == (None, "writable by group or others (mode "
                                                       "1777)")
    assert _mode(shared) == 0o1777 and (shared / "theirs.txt").exists()
    readable = tmp_path / "readable"
    readable.mkdir()
    os.chmod(readable, 0o755)
    assert private_folder(readable, own=False) == (readable, "")
    assert _mode(readable) == 0o755  # used as it is: nobody else can write into it
    code = "import numba, rfpt; print(numba.config.CACHE_DIR)"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**env, "RFPT_CACHE_DIR": str(shared)}, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert not proc.stdout.strip().startswith(str(shared))
    assert "writable by group or others" in proc.stderr
    assert os.listdir(shared) == ["theirs.txt"]


@pytest.mark.skipif(os.geteuid() != 0, reason="chown to another uid needs root")
def test_a_folder_of_another_account_is_refused(tmp_path):
    theirs = tmp_path / "theirs"
    theirs.mkdir(mode=0o777)
    os.chmod(theirs, 0o777)
    (theirs / "planted.nbi").write_bytes(b"their pickle")
    os.chown(theirs, OTHER_UID, -1)
    folder, why = private_folder(theirs)
    assert folder is None and f"owned by uid {OTHER_UID}" in why
    assert (theirs / "planted.nbi").read_bytes() == b"their pickle"  # not ours to touch
    link = tmp_path / "link"
    link.symlink_to(tmp_path)
    assert private_folder(link) == (None, "a symbolic link")


@pytest.mark.skipif(os.geteuid() != 0, reason="chown to another uid needs root")
def test_rfpt_refuses_a_foreign_cache_and_uses_a_private_temporary_one(tmp_path):
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    os.chown(theirs, OTHER_UID, -1)
    code = ("import numba, rfpt, os, stat; from rfpt._jit_cache import cache_dir; "
            "d = cache_dir(); st = os.lstat(d); "
            "print(numba.config.CACHE_DIR == str(d), stat.S_IMODE(st.st_mode) == 0o700, "
            "st.st_uid == os.geteuid(), str(d).startswith(os.environ['RFPT_CACHE_DIR']))")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    for given in ({"RFPT_CACHE_DIR": str(theirs)},
                  {"RFPT_CACHE_DIR": str(tmp_path / "mine"), "NUMBA_CACHE_DIR": str(theirs)}):
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              env={**env, **given}, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.split() == ["True", "True", "True", "False"]
        assert "not used (owned by uid 4242" in proc.stderr
    assert os.listdir(theirs) == []  # nothing written into the foreign folder


def test_this_process_cache_and_generated_code_folder_are_private():
    for folder in (cache_dir(),):
        st = os.lstat(folder)
        assert stat.S_ISDIR(st.st_mode) and _mode(folder) == 0o700
        assert st.st_uid == os.geteuid()
