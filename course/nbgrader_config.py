"""nbgrader configuration of the origami_lab course (see course/README.md).

The instructor source is the repository's notebooks: ``source/<lab>/<lab>.ipynb`` are
links to ``notebooks/<lab>.ipynb``. Student versions go to ``release/``.
"""

c = get_config()  # noqa: F821 (nbgrader provides get_config)

c.CourseDirectory.course_id = "origami_lab"
c.CourseDirectory.root = "."
# The student's cell keeps the name the check reads, so that Run All works before anyone
# has answered: the check says "not answered yet" instead of raising NameError.
c.ClearSolutions.code_stub = {"python": "answer = None  # YOUR ANSWER HERE"}
c.ClearSolutions.text_stub = "YOUR ANSWER HERE"
# Each lab runs in well under a minute on the mock (ORIGAMI_LAB_UNDER_TEST=1).
c.ExecutePreprocessor.timeout = 120
c.Execute.timeout = 120
