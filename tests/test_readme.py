"""Every Python block and command of README.md runs as written (issue 27, item 7).

The blocks run in README order in one scratch folder that holds the repository's ``examples/``,
``experiments/`` and ``torch_explore/`` (for the paths the README names) and ``.venv`` (the
environment running the tests, for ``.venv/bin/...`` commands). Each Python block runs alone,
in a fresh namespace: it must carry its own set-up. A block is marked for ``make test-slow``
by the comment ``<!-- readme-test: slow -->`` on the line before it, or skipped, with the
reason, by ``<!-- readme-test: skip (why) -->``.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
MARK = re.compile(r"<!-- readme-test: (\w+)(?: \((.*?)\))? -->\s*$")


def blocks() -> list[tuple[str, str, str, str]]:
    """``(id, language, code, mark)`` of every fenced python or bash block, in order."""
    text = README.read_text()
    out = []
    for m in FENCE.finditer(text):
        lang, code = m.group(1), m.group(2)
        if lang not in ("python", "bash"):
            continue
        line = text.count("\n", 0, m.start()) + 1
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        mark = MARK.search(before)
        out.append((f"{lang}-line{line}", lang, code, mark.group(1) if mark else ""))
    return out


BLOCKS = blocks()


def params():
    for ident, lang, code, mark in BLOCKS:
        # slow blocks include the whole paper protocol (~15 min on 2 cores)
        marks = [pytest.mark.slow, pytest.mark.timeout(3600)] if mark == "slow" else []
        if mark == "skip":
            marks.append(pytest.mark.skip(reason="marked skip in README.md"))
        yield pytest.param(lang, code, id=ident, marks=marks)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("readme")
    for name in ("examples", "experiments", "torch_explore"):
        (d / name).symlink_to(ROOT / name)
    (d / ".venv").symlink_to(Path(sys.prefix))  # the environment running the tests
    shared = ROOT.parent / "shared"  # what the README's ../shared names, beside the clone
    if shared.exists() and not (d.parent / "shared").exists():
        (d.parent / "shared").symlink_to(shared)
    return d


def commands(code: str) -> list[str]:
    """The shell commands of a bash block: continuation lines joined, comments dropped."""
    joined = code.replace("\\\n", " ")
    return [c for line in joined.splitlines() if (c := line.split("#", 1)[0].strip())]


def test_the_readme_has_blocks_and_marks_that_mean_something():
    marks = {mark for *_, mark in BLOCKS}
    assert marks <= {"", "slow", "skip"}, marks
    assert sum(lang == "python" for _, lang, _, _ in BLOCKS) >= 10
    assert sum(lang == "bash" for _, lang, _, _ in BLOCKS) >= 4
    skipped = [ident for ident, *_, mark in BLOCKS if mark == "skip"]
    assert len(skipped) <= 1, skipped  # only the quick start (make test is this suite)


@pytest.mark.parametrize(("lang", "code"), list(params()))
def test_readme_block_runs_as_written(lang, code, scratch, monkeypatch):
    monkeypatch.chdir(scratch)
    if lang == "python":
        # a fresh interpreter per block: nothing carries over from another block or test
        env = dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1")
        done = subprocess.run([sys.executable, "-c", code], cwd=scratch, env=env,
                              capture_output=True, text=True, timeout=600)  # fmt: skip
        assert done.returncode == 0, f"the block failed:\n{code}\n{done.stderr[-3000:]}"
        return
    for command in commands(code):
        argv = shlex.split(command)
        assert argv[0].startswith(".venv/bin/"), command
        if not (scratch / argv[0]).exists():
            pytest.skip(f"{argv[0]}: the tests do not run in a virtual environment with it")
        done = subprocess.run(argv, cwd=scratch, capture_output=True, text=True, timeout=3600,
                              env=dict(os.environ, MPLBACKEND="Agg"))  # fmt: skip
        assert done.returncode == 0, f"{command}\n{done.stderr[-3000:]}"
