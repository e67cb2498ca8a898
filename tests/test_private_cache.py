"""The compiled-code cache lives only in a folder of the user's with mode 0700 (rfpt._jit_cache):
another account's folder is refused, a loose one of the user's tightened or re-created."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from rfpt._jit_cache import cache_dir, private_folder
from rfpt.sim._specialize import generated_dir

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
    for folder in (cache_dir(), generated_dir()):
        st = os.lstat(folder)
        assert stat.S_ISDIR(st.st_mode) and _mode(folder) == 0o700
        assert st.st_uid == os.geteuid()
