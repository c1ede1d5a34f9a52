"""The course with nbgrader itself: student versions, and the scores autograde gives them.

The repository's notebooks are the instructor source. Three submissions of every lab go
through ``nbgrader generate_assignment`` and ``nbgrader autograde`` with the course's own
``course/nbgrader_config.py``: the instructor source itself (full marks), the untouched
student version (zero), and the source with one known wrong answer (exactly that
exercise's points off).

Most exercises are autograded (a solution cell, then a locked check). An open question
("why …?") has a manually graded answer cell, a markdown cell that is both solution and
grade (nbgrader's "Manually graded answer"): autograde leaves the instructor's model
answer for a person to grade and gives an unanswered one zero.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import require

ROOT = Path(__file__).parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
ASSIGNMENT = "labs"
WRONG_NOTEBOOK = "02_bridge_design"
WRONG_CELL = "ex02_2"  # the power in the thread …
WRONG_ANSWER = "answer = 2.5  # the whole bridge's power"  # … answered per bridge
# One wrong answer in each of these labs: (notebook, grade cell, its new source, the mistake
# the check must name).
WRONG = {
    WRONG_NOTEBOOK: (WRONG_CELL, f"# your value in W\n{WRONG_ANSWER}", "a power per bridge"),
    "07_control_and_stacking": (
        "ex07_1",  # θ of a tip target …
        "# θ [deg]\nanswer = 2 * np.arctan2(15.0, 135.0)  # … left in radians",
        "radians for degrees",
    ),
}


WRITTEN = "Answer in words"  # what a question with a written answer tells the student
ASKS_WORDS = re.compile(r"\b(why|how could|explain|describe|in words)\b", re.IGNORECASE)


def _grade_cells(nb):
    """Every cell that carries points: autograded checks and manually graded answers."""
    return [c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade")]


def _check_cells(nb):
    """The autograded checks (locked code cells with hidden tests)."""
    return [c for c in _grade_cells(nb) if not c.metadata["nbgrader"].get("solution")]


def _answer_cells(nb):
    """The manually graded written answers (markdown cells, solution and grade)."""
    return [c for c in _grade_cells(nb) if c.metadata["nbgrader"].get("solution")]


def test_every_exercise_is_marked_for_nbgrader():
    """Each notebook's checks are locked grade cells after their solution cell, with points;
    each written answer is a manually graded markdown cell right after its check."""
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        ids = [c.metadata["nbgrader"]["grade_id"] for c in nb.cells if "nbgrader" in c.metadata]
        assert len(ids) == len(set(ids)), f"{path.name}: grade_ids repeat: {ids}"
        checks = _check_cells(nb)
        assert checks, f"{path.name} has no graded exercise"
        for c in checks:
            meta = c.metadata["nbgrader"]
            assert meta["locked"] and meta["points"] > 0 and meta["schema_version"] == 3
            assert c.cell_type == "code", f"{path.name} {meta['grade_id']}"
            assert "### BEGIN HIDDEN TESTS" in c.source, f"{path.name} {meta['grade_id']}"
        for c in nb.cells:
            meta = c.metadata.get("nbgrader", {})
            if meta.get("solution") and c.cell_type == "code":
                assert "### BEGIN SOLUTION" in c.source and "answer =" in c.source
        for c in _answer_cells(nb):
            meta = c.metadata["nbgrader"]
            where = f"{path.name} {meta['grade_id']}"
            assert c.cell_type == "markdown" and not meta["locked"], where
            assert meta["points"] > 0 and meta["schema_version"] == 3, where
            model = c.source.strip()
            assert model.startswith("### BEGIN SOLUTION"), where
            assert model.endswith("### END SOLUTION") and len(model) > 200, where
            before = nb.cells[nb.cells.index(c) - 1].metadata.get("nbgrader", {})
            assert before.get("grade") and not before.get("solution"), f"{where}: not after a check"


def _exercises(nb):
    """(statement, cells from the solution on) of each autograded exercise: the statement is
    the text right above its solution cell."""
    cells = nb.cells
    for i, c in enumerate(cells):
        if c.cell_type == "code" and c.metadata.get("nbgrader", {}).get("solution"):
            j = i
            while j > 0 and cells[j - 1].cell_type == "markdown" and not cells[j - 1].metadata:
                j -= 1
            statement = " ".join(" ".join(x.source for x in cells[j:i]).split())
            yield statement, cells[i:]


def test_every_question_to_answer_in_words_has_its_answer_cell():
    """An exercise that asks why (or how, or to explain) gets a cell to write the answer
    in, graded by a person, right under its check; and only such an exercise."""
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        answers, n_answered = _answer_cells(nb), 0
        for statement, (solution, _, *rest) in _exercises(nb):
            where = f"{path.name} {solution.metadata['nbgrader']['grade_id']}"
            asks_words = ASKS_WORDS.search(statement) is not None
            answered = bool(rest) and rest[0] in answers
            assert asks_words == answered, f"{where}: asks for words: {asks_words}"
            assert (WRITTEN in statement) == answered, f"{where}: say where to write it"
            n_answered += answered
        assert n_answered == len(answers), f"{path.name}: an answer cell off its exercise"


def _nbgrader(root: Path, *args: str) -> None:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"  # alembic
    env["PYTHONPATH"] = f"{ROOT}{os.pathsep}{env.get('PYTHONPATH', '')}"  # the kernels' kit
    env["ORIGAMI_LAB_UNDER_TEST"] = "1"  # the mock as fast as it is read, nothing waits
    proc = subprocess.run(
        [sys.executable, "-m", "nbgrader", *args, "--force"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, f"nbgrader {' '.join(args)} failed:\n{proc.stderr[-4000:]}"


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """A course directory, its student versions, and the three submissions autograded."""
    require(importlib.util.find_spec("nbgrader") is not None, "needs nbgrader (.[course])")
    root = tmp_path_factory.mktemp("course")
    shutil.copy(ROOT / "course" / "nbgrader_config.py", root)
    source = root / "source" / ASSIGNMENT
    source.mkdir(parents=True)
    for p in NOTEBOOKS:
        shutil.copy(p, source)
    _nbgrader(root, "generate_assignment", ASSIGNMENT)

    def submit(student: str, folder: Path, names=None) -> Path:
        dest = root / "submitted" / student / ASSIGNMENT
        dest.mkdir(parents=True)
        for p in sorted(folder.glob("*.ipynb")):
            if names is None or p.stem in names:
                shutil.copy(p, dest)
        return dest

    submit("instructor", source)
    submit("untouched", root / "release" / ASSIGNMENT)
    wrong = submit("one_wrong", source, names=set(WRONG))
    for name, (grade_id, answer, _) in WRONG.items():
        nb = nbformat.read(wrong / f"{name}.ipynb", as_version=4)
        (cell,) = [
            c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == grade_id
        ]
        cell.source = answer
        nbformat.write(nb, wrong / f"{name}.ipynb")
    _nbgrader(root, "autograde", ASSIGNMENT)

    from nbgrader.api import Gradebook

    scores, manual = {}, {}
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gb:
        for student in ("instructor", "untouched", "one_wrong"):
            sub = gb.find_submission(ASSIGNMENT, student)
            for nb_sub in sub.notebooks:
                scores[student, nb_sub.name] = (nb_sub.score, nb_sub.max_score)
                manual[student, nb_sub.name] = sorted(
                    g.name for g in nb_sub.grades if g.needs_manual_grade
                )
        # a grader gives the instructor's written answers their points, as formgrader would
        for nb_sub in gb.find_submission(ASSIGNMENT, "instructor").notebooks:
            for g in nb_sub.grades:
                if g.needs_manual_grade:
                    g.manual_score = g.max_score
                    g.needs_manual_grade = False
        gb.db.commit()
        for nb_sub in gb.find_submission(ASSIGNMENT, "instructor").notebooks:
            scores["instructor, graded", nb_sub.name] = (nb_sub.score, nb_sub.max_score)
    return root, scores, manual


def _points(name: str, cells=_grade_cells) -> float:
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    return sum(c.metadata["nbgrader"]["points"] for c in cells(nb))


def _ids(name: str, cells) -> list[str]:
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    return sorted(c.metadata["nbgrader"]["grade_id"] for c in cells(nb))


@pytest.mark.slow
def test_student_versions_hold_no_solution_and_no_hidden_check(graded):
    root, _, _ = graded
    for p in NOTEBOOKS:
        student = nbformat.read(root / "release" / ASSIGNMENT / p.name, as_version=4)
        text = "\n".join(c.source for c in student.cells)
        assert "BEGIN SOLUTION" not in text and "BEGIN HIDDEN TESTS" not in text, p.name
        assert "assert result" not in text and "For grading" not in text, p.name
        answers = [c for c in student.cells if "YOUR ANSWER HERE" in c.source]
        code = [c.source for c in answers if c.cell_type == "code"]
        words = [c.source for c in answers if c.cell_type == "markdown"]
        assert code and all("answer = None" in a for a in code), p.name
        assert words == ["YOUR ANSWER HERE"] * len(_answer_cells(student)), p.name


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_autograde_gives_the_source_full_marks_and_the_untouched_version_zero(graded, path):
    root, scores, manual = graded
    total, auto = _points(path.stem), _points(path.stem, _check_cells)
    # autograde gives the source every check's points and leaves its written answers (the
    # model answers) to a grader, who gives them theirs
    assert scores["instructor", path.stem] == (auto, total)
    assert manual["instructor", path.stem] == _ids(path.stem, _answer_cells)
    assert scores["instructor, graded", path.stem] == (total, total)
    # an unanswered written answer is zero without a grader
    assert scores["untouched", path.stem] == (0.0, total)
    assert manual["untouched", path.stem] == []
    # The untouched version runs top to bottom: only the restored hidden checks fail.
    nb = nbformat.read(root / "autograded" / "untouched" / ASSIGNMENT / path.name, as_version=4)
    failing = [
        c.metadata.get("nbgrader", {}).get("grade_id", f"cell {i}")
        for i, c in enumerate(nb.cells)
        if any(o.output_type == "error" for o in c.get("outputs", []))
    ]
    assert sorted(failing) == _ids(path.stem, _check_cells), (
        f"{path.name}: errors outside the graded checks: {failing}"
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", list(WRONG))
def test_one_wrong_answer_costs_exactly_its_points_and_names_the_mistake(graded, name):
    root, scores, _ = graded
    grade_id, _, mistake = WRONG[name]
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    (check_cell,) = [
        c for c in _check_cells(nb) if c.metadata["nbgrader"]["grade_id"] == grade_id + "_check"
    ]
    points = check_cell.metadata["nbgrader"]["points"]
    total = _points(name)
    assert scores["one_wrong", name] == (_points(name, _check_cells) - points, total)
    graded_nb = nbformat.read(
        root / "autograded" / "one_wrong" / ASSIGNMENT / f"{name}.ipynb", as_version=4
    )
    (cell,) = [
        c
        for c in graded_nb.cells
        if c.metadata.get("nbgrader", {}).get("grade_id") == grade_id + "_check"
    ]
    errors = [o for o in cell.outputs if o.output_type == "error"]
    assert errors and mistake in errors[0].evalue
