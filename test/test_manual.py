"""The manual builds with warnings as errors, its scenario-key table is SCHEMA, and every shell command
that the front page or the manual shows names an executable that exists and answers --help."""

import html
import os
import re
import shlex
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from smrac_ros.scenario import all_fields

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md"] + sorted((REPO / "doc").rglob("*.md"))
VENV_BIN = Path(sys.executable).parent
FENCE = re.compile(r"```(?:bash|sh|shell|console)\n(.*?)```", re.S)
INLINE = re.compile(r"`((?:scripts/|\.venv/bin/|python |ros2 run )[^`]+)`")
SHELL_BUILTINS = {"cd", "source", "export"}
# ROS 2's own command line, from a full ROS install: not on PyPI, so not here. `ros2 run smrac_ros X`
# is checked as our executable X; these verbs are ROS's, and this list is every one the pages use.
ROS2_VERBS_NOT_HERE = {"lifecycle", "param", "service", "bag", "topic"}


@pytest.fixture(scope="module")
def built_manual(tmp_path_factory):
    out = tmp_path_factory.mktemp("manual")
    r = subprocess.run(["bash", str(REPO / "scripts" / "docs"), "--output", str(out)], cwd=REPO,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"the manual does not build with warnings as errors:\n{r.stdout}\n{r.stderr}"
    return out


def test_the_manual_builds_with_warnings_as_errors_and_has_every_page(built_manual):
    for page in ("index", "running", "node_stack", "own_graph", "actuators", "campaigns", "jsbsim_f16",
                 "performance", "faults", "paper_notes", "core", "api", "spacecraft", "systems"):
        assert (built_manual / f"{page}.html").is_file(), page
    api = (built_manual / "api.html").read_text()
    # the API reference is rendered from the numpydoc docstrings, not shown as raw reStructuredText
    assert 'id="smrac_ros.core.law.SmracController"' in api
    assert ".. py:" not in api and "!! processed by numpydoc !!" not in api


def test_the_built_manual_reads_as_a_reader_sees_it(built_manual):
    """Equations typeset, not raw $$ ... $$; an included results table adds no heading of its own to the
    navigation; wide tables wrap instead of hiding behind a scroll bar."""
    index = (built_manual / "index.html").read_text()
    assert "$$" not in index and 'class="math' in index
    for page in built_manual.glob("*.html"):
        assert "Comparison: spacecraft (spacecraft)" not in page.read_text(), page.name
    assert "white-space: normal" in (built_manual / "_static" / "tables.css").read_text()
    assert "_static/tables.css" in index


def test_the_scenario_key_table_is_the_schema(built_manual):
    text = html.unescape(re.sub(r"<[^>]+>", "", (built_manual / "running.html").read_text()))
    for field in (f for _, fields in all_fields() for f in fields):
        assert field.key in text, field.key
        assert " ".join(field.description.split()[:4]) in " ".join(text.split()), field.key


def _commands():
    """Every command line the pages show: fenced shell blocks, and inline code that starts as a command."""
    found = []
    for page in PAGES:
        text = page.read_text()
        blocks = [b.replace("\\\n", " ") for b in FENCE.findall(text)]
        lines = [ln for b in blocks for ln in b.splitlines()] + INLINE.findall(text)
        for line in lines:
            line = re.sub(r"\s#.*$", "", line).strip()
            for part in re.split(r"&&|;|\|(?!\|)", line):
                words = shlex.split(part.replace("<this repo>", "REPO").rstrip("&").strip())
                while words and re.match(r"^[A-Z_]+=", words[0]):      # VAR=value prefixes
                    words.pop(0)
                if words:
                    found.append((page.relative_to(REPO).as_posix(), words))
    return found


def _help_argv(words):
    """The argv that asks this command for --help, or None for a shell builtin / ROS's own CLI."""
    exe = words[0]
    if exe in SHELL_BUILTINS:
        return None
    if exe == "ros2":
        if words[1] == "run":
            assert words[2] == "smrac_ros", words
            return [str(VENV_BIN / words[3]), "--help"]
        assert words[1] in ROS2_VERBS_NOT_HERE, f"a ros2 verb the test does not know: {words}"
        return None
    if exe == "python":
        if words[1] == "-m":
            return [sys.executable, "-m", words[2], "--help"]
        return [sys.executable, str(REPO / words[1]), "--help"]
    if exe.startswith("scripts/"):
        return ["bash", str(REPO / exe), "--help"]
    if exe.startswith(".venv/bin/"):
        return [str(VENV_BIN / exe.split("/")[-1]), "--help"]
    if exe == "git":
        return ["git", "--version"]         # `git clone --help` opens a man page
    found = shutil.which(exe, path=f"{VENV_BIN}:{os.environ.get('PATH', '')}")
    assert found, f"{exe}: not installed"
    # a command with a subcommand (dask scheduler, colcon build) is asked for that subcommand's help
    sub = [words[1]] if len(words) > 1 and not words[1].startswith("-") and exe in ("dask", "colcon") else []
    return [found, *sub, "--help"]


def test_every_shown_command_exists_and_answers_help():
    seen = {}
    for page, words in _commands():
        argv = _help_argv(words)
        if argv is not None and tuple(argv) not in seen:
            seen[tuple(argv)] = (page, words)
    # one process a command, two at a time: each --help is mostly an interpreter's start-up
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = pool.map(lambda argv: subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=120),
                           [list(k) for k in seen])
        for (key, (page, words)), r in zip(seen.items(), results):
            assert r.returncode == 0, f"{page}: {' '.join(words)} -> {' '.join(key)} exited {r.returncode}:\n{r.stderr[-2000:]}"
            assert r.stdout.strip(), f"{page}: {' '.join(key)} printed no help"
    # the pages show the project's own commands, not only ROS's
    assert sum("scripts/" in " ".join(k) for k in seen) >= 5, seen


# An issue number of ours means nothing to a user, who cannot see the tracker: a target is named by
# what it is. An upstream project's issue (Fast DDS, rclpy, Basilisk, ...) is a public reference.
TRACKER_CITATION = re.compile(r"\b(?:issues?|tasks?)\s+#?\d+", re.I)
UPSTREAM = re.compile(r"(?:Fast ?DDS|Fast-DDS|rclpy|rclcpp|rmw\w*|Basilisk|JSBSim|numba|Dask|distributed|mcap|"
                      r"ROS 2|python-control|Sphinx|MyST)\W+(?:\w+\W+){0,2}$", re.I)


def test_no_file_of_the_tree_cites_the_tracker():
    files = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    found = []
    for name in files:
        path = REPO / name
        if not path.is_file() or path.suffix not in {".py", ".md", ".yaml", ".yml", ".txt", ".cfg", ".xml", ".sh", ""}:
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for m in TRACKER_CITATION.finditer(text):
            if not UPSTREAM.search(text[max(0, m.start() - 40):m.start()]):
                found.append(f"{name}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}")
    assert found == [], "the tracker's issue numbers, which users cannot see:\n" + "\n".join(found)
