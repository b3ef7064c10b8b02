"""The persistent derivation cache (pt_codegen.core.derivations): a second process reads what
the first derived (equal result, no derivation), a damaged file is derived again, a folder that
others may read is never used, and the key names the code, so a code change starts afresh."""
from __future__ import annotations

import os
import subprocess
import sys

from pt_codegen.core import derivations

PROBE = """
import sys
from pt_codegen.core.derivations import derivation
calls = []
@derivation
def probe(n):
    calls.append(n)
    return {"n": n, "sq": n * n}
r = probe(7)
print(r["sq"], len(calls))
"""


def _run(tmp, extra_env=None):
    env = {k: v for k, v in os.environ.items() if k != "PT_CODEGEN_NO_CACHE"}
    env.update(TMPDIR=str(tmp), **(extra_env or {}))
    r = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def test_second_process_reads_the_first_ones_result(tmp_path):
    assert _run(tmp_path) == ["49", "1"]  # derived
    assert _run(tmp_path) == ["49", "0"]  # read back, not derived
    (base,) = tmp_path.glob("pt_codegen_derivations-*")
    (folder,) = base.iterdir()
    assert folder.name == derivations.code_fingerprint()[:16]
    for f in folder.iterdir():
        f.write_bytes(b"not a pickle")
    assert _run(tmp_path) == ["49", "1"]  # damaged: derived again
    assert _run(tmp_path) == ["49", "0"]


def test_an_unsafe_folder_is_never_read(tmp_path):
    assert _run(tmp_path) == ["49", "1"]
    (base,) = tmp_path.glob("pt_codegen_derivations-*")
    os.chmod(base, 0o755)  # readable by others: a planted pickle could sit there
    assert _run(tmp_path) == ["49", "1"]


def test_switched_off(tmp_path):
    assert _run(tmp_path) == ["49", "1"]
    assert _run(tmp_path, {"PT_CODEGEN_NO_CACHE": "1"}) == ["49", "1"]


PLANTED = """
import types
from pt_codegen.core.derivations import derivation
import pt_codegen.model.plant as real
calls = []
@derivation
def probe(mod):
    calls.append(1)
    return mod.__name__
planted = types.ModuleType("pt_codegen.model.plant")  # same name, built in memory
print(probe(real), probe(planted), len(calls))
"""


def test_a_module_built_in_memory_is_never_taken_for_the_file_of_the_same_name(tmp_path):
    """A test's planted scheme (a fresh module with the real one's name) must not be answered
    with the real scheme's derivation from disk, or the planted defect would pass unseen."""
    env = {k: v for k, v in os.environ.items() if k != "PT_CODEGEN_NO_CACHE"}
    env["TMPDIR"] = str(tmp_path)
    for want in ("2", "1"):  # first run derives both; the second reads the real one back only
        r = subprocess.run([sys.executable, "-c", PLANTED], env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert r.stdout.split() == ["pt_codegen.model.plant", "pt_codegen.model.plant", want]
