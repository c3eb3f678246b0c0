"""The derived F-16's cache entry belongs to no installation: a second venv makes it, is deleted, and
the project's venv still flies the F-16 from it; a damaged entry is rebuilt; a cache that cannot be
written is named as the environment's fault (exit 1), never as an invalid scenario."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path


from smrac_ros.aircraft import jsbsim_f16 as J

REPO = Path(__file__).resolve().parents[1]
SHORT_F16 = ["--config", str(REPO / "config" / "f16_ideal.yaml"), "-p", "scenario.duration:=0.3", "--no-report"]


def _pin(name: str) -> str:
    """The exact version requirements.txt (or constraints.txt) pins, e.g. 'jsbsim==1.3.3'."""
    for f in ("requirements.txt", "constraints.txt"):
        m = re.search(rf"^{re.escape(name)}==(\S+)", (REPO / f).read_text(), flags=re.M | re.I)
        if m:
            return f"{name}=={m.group(1)}"
    raise AssertionError(f"{name} is pinned nowhere")


def _env(cache: Path) -> dict:
    env = dict(os.environ, SMRAC_CACHE=str(cache))
    env.pop("PYTHONPATH", None)
    return env


def _run_all(tmp_path: Path, cache: Path, name: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("run_all")
    return subprocess.run([str(exe), *SHORT_F16, "--in-process", "--output", str(tmp_path / name)],
                          env=_env(cache), capture_output=True, text=True, timeout=300)


# the second installation: derive the entry, load it and step it, with nothing but jsbsim and numpy
SECOND_INSTALL_FLIGHT = """
import sys
sys.path.insert(0, sys.argv[1])
import jsbsim
from smrac_ros.aircraft import jsbsim_f16 as J
assert J.installed_root() == __import__("pathlib").Path(jsbsim.get_default_root_dir())
root = J.direct_model()
fdm = J.new_fdm(0.01)
fdm["ic/h-sl-ft"] = 5000.0
fdm["ic/vt-fps"] = 900.0
assert fdm.run_ic()
for _ in range(50):
    assert fdm.run()
print(root)
"""


def test_an_entry_made_by_a_deleted_installation_still_flies_from_another(tmp_path):
    cache = tmp_path / "cache"
    venv2 = tmp_path / "second_venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv2)], check=True, timeout=120)
    pip = subprocess.run([sys.executable, "-m", "pip", "--python", str(venv2 / "bin" / "python"), "install", "-q",
                          "--no-deps", "--disable-pip-version-check", _pin("jsbsim"), _pin("numpy")],
                         capture_output=True, text=True, timeout=600)
    assert pip.returncode == 0, pip.stderr
    second = subprocess.run([str(venv2 / "bin" / "python"), "-c", SECOND_INSTALL_FLIGHT, str(REPO)],
                            env=_env(cache), capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    entry = Path(second.stdout.strip().splitlines()[-1])
    assert entry.parent == cache / "jsbsim"
    # self-contained: no link anywhere in it, so nothing of the second venv is needed
    assert not [p for p in entry.rglob("*") if p.is_symlink()]
    assert (entry / "engine" / "F100-PW-229.xml").is_file()

    # side by side: the project's venv uses the same entry (same data, same key)
    side = _run_all(tmp_path, cache, "side_by_side")
    assert side.returncode == 0, side.stderr
    assert sorted(p.name for p in (cache / "jsbsim").iterdir()) == [entry.name]

    shutil.rmtree(venv2)
    after = _run_all(tmp_path, cache, "after_delete")
    assert after.returncode == 0, after.stderr
    assert (tmp_path / "after_delete" / "run.mcap").stat().st_size > 0


def test_a_damaged_entry_is_rebuilt_by_itself(tmp_path, monkeypatch):
    monkeypatch.setenv("SMRAC_CACHE", str(tmp_path / "cache"))
    root = J.direct_model()
    shutil.rmtree(root / "engine")                  # as a user cleaning up by hand might
    fdm = J.new_fdm(0.01)
    fdm["ic/h-sl-ft"] = 5000.0
    fdm["ic/vt-fps"] = 900.0
    assert fdm.run_ic() and fdm.run()
    assert (root / "engine" / "F100-PW-229.xml").is_file()
    (root / J.COMPLETE_MARKER).unlink()             # an entry without its marker: half made, never used
    assert J.direct_model() == root and (root / J.COMPLETE_MARKER).is_file()
    assert not [p for p in root.parent.iterdir() if p != root]     # no temporary or discarded copy left


def test_an_unwritable_cache_is_the_environments_fault_not_the_scenarios(tmp_path, capfd):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    r = _run_all(tmp_path, blocker / "cache", "unwritable")
    assert r.returncode == 1, r.stderr
    assert "invalid scenario" not in r.stderr
    assert f"cache folder {blocker / 'cache' / 'jsbsim'}" in r.stderr
    assert "set SMRAC_CACHE to a writable folder" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr      # one line, no traceback
    assert not (tmp_path / "unwritable").exists()                  # refused before any output is made


def test_a_missing_jsbsim_names_the_package_and_the_fix(tmp_path):
    # an interpreter where jsbsim cannot be imported: the import is blocked, everything else is there
    code = ("import sys; sys.modules['jsbsim'] = None\n"
            "from smrac_ros.tools import run_all\n"
            f"sys.exit(run_all.main({SHORT_F16!r} + ['--output', {str(tmp_path / 'out')!r}]))")
    r = subprocess.run([sys.executable, "-c", code], env=_env(tmp_path / "cache"), capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 1, r.stderr
    assert "the jsbsim package is not installed" in r.stderr and "pip install -r requirements.txt" in r.stderr
    assert "invalid scenario" not in r.stderr
