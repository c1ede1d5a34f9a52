"""Every notebook in notebooks/ runs top to bottom in a fresh kernel, and is stored clean."""

from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))
TIME_LIMIT_S = 60  # per cell; each notebook should take well under 30 s in all


def test_there_are_notebooks():
    assert NOTEBOOKS, "notebooks/ holds no .ipynb: the lab sequence is missing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    dirty = [
        i
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code" and (c.get("outputs") or c.get("execution_count"))
    ]
    assert not dirty, f"{path.name}: cells {dirty} carry outputs; clear them before committing"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    nb = nbformat.read(path, as_version=4)
    # Notebooks write their files into the working directory: keep the repo clean.
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ORIGAMI_LAB_UNDER_TEST", "1")
    client = NotebookClient(
        nb,
        timeout=TIME_LIMIT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    t0 = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - t0
    print(f"{path.name}: {elapsed:.1f} s")


def test_no_working_file_of_a_notebook_is_committed():
    """What the notebooks write where they run (a student's take.csv, tendon_maps.json…)
    stays out of the kit: run from the repository's root, they left theirs in it."""
    root = Path(__file__).resolve().parents[1]
    got = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True)
    if got.returncode:
        pytest.skip("not a git checkout")
    at_root = {f for f in got.stdout.splitlines() if "/" not in f}
    text = "".join(path.read_text(encoding="utf-8") for path in NOTEBOOKS)
    written = set(re.findall(r"[\w.-]+\.(?:json|csv|txt|rec)\b", text))
    assert not sorted(at_root & written)
