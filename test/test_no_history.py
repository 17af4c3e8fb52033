"""The product carries no history: no work-log numbers ("stop" or "issue" followed by a
number, with a space or a hyphen, any case) and no CI incident notes ("a CI run ...") in
the package, the messages, the launch file, the tests, the config, the docs or the
README. What is true now and why belongs there; how it came to be belongs in
the commit messages, and dated measurements under docs/perf/ (without such numbers).

Every text file below those places is read but this one, whose examples of what the
check finds would be hits (``OWN_EXAMPLES``).
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PLACES = ("uvg_ros", "msg_defs", "launch", "test", "config", "docs", "README.md")
#: The words, then a space or a hyphen, then a number; or an incident's "CI run".
HISTORY = re.compile(r"\b(stop|issue)[ -][0-9]+|\bCI[ -]runs?\b", re.IGNORECASE)
SKIPPED_DIRS = {"__pycache__", ".pytest_cache", ".mypy_cache"}
#: The one file not read: this test, for its examples of hits.
OWN_EXAMPLES = Path(__file__).resolve()


def product_files(root: Path = REPO):
    for place in PLACES:
        path = root / place
        if path.is_file():
            yield path
            continue
        for found in sorted(path.rglob("*")):
            if found.is_file() and found.resolve() != OWN_EXAMPLES \
                    and not SKIPPED_DIRS & set(found.relative_to(root).parts):
                yield found


def history_hits(root: Path = REPO) -> list[str]:
    """``path:line: text`` of every line with a work-log number (text files only)."""
    hits = []
    for path in product_files(root):
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # figures, binary data
        for number, line in enumerate(text.splitlines(), 1):
            if HISTORY.search(line):
                hits.append(f"{path.relative_to(root)}:{number}: {line.strip()[:120]}")
    return hits


def test_the_pattern_finds_the_numbers_and_not_the_words():
    found = ["stop 31", "Stop-27", "ISSUE 12", "issue-11", "(stop 5)", "stop 3.",
             "a CI run's launcher", "in CI runs"]
    for text in found:
        assert HISTORY.search(text), text
    for text in ("the run stops", "stop N", "issue N", "nonstop 3", "stops 3", "stop: 3",
                 "reissue 4", ".ci/run", "CI-free", "CI: run it"):
        assert not HISTORY.search(text), text


def test_the_check_reads_every_place_and_reports_path_and_line(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("fine\nas measured in stop 30\n")
    (tmp_path / "uvg_ros" / "__pycache__").mkdir(parents=True)
    (tmp_path / "uvg_ros" / "__pycache__" / "m.pyc").write_bytes(b"issue 1 \xff\xfe")
    (tmp_path / "uvg_ros" / "m.py").write_text("# see issue-12\n")
    (tmp_path / "README.md").write_text("Issue 3\n")
    (tmp_path / "elsewhere.md").write_text("stop 4\n")  # not a product place
    assert history_hits(tmp_path) == ["uvg_ros/m.py:1: # see issue-12",
                                      "docs/a.md:2: as measured in stop 30",
                                      "README.md:1: Issue 3"]


def test_the_product_carries_no_work_log_numbers():
    hits = history_hits()
    assert not hits, (f"{len(hits)} lines name a stop or issue number (say what is true "
                      "now; history goes in commit messages, dated figures in docs/perf/):\n"
                      + "\n".join(hits))
