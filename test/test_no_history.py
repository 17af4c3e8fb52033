"""The product carries no history: no work-log numbers ("stop" or "issue" followed by a
number, with a space or a hyphen, any case) and no CI incident notes (what one run of CI did) in
the package, the messages, the launch file, the tests, the config, the docs or the
README. What is true now and why belongs there; how it came to be belongs in
the commit messages, and dated measurements under docs/perf/ (without such numbers).

Every text file below those places is read, this one too: its examples of what the check
finds are put together at run time (``mark``).
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PLACES = ("uvg_ros", "msg_defs", "launch", "test", "config", "docs", "README.md")
#: The words, then a space or a hyphen, then a number; or an incident's run of CI.
HISTORY = re.compile(r"\b(stop|issue)[ -][0-9]+|\bCI[ -]runs?\b", re.IGNORECASE)
SKIPPED_DIRS = {"__pycache__", ".pytest_cache", ".mypy_cache"}


def mark(word: str, separator: str, number: int | str) -> str:
    """An example of what the check finds, put together here so this file holds none."""
    return f"{word}{separator}{number}"


def product_files(root: Path = REPO):
    for place in PLACES:
        path = root / place
        if path.is_file():
            yield path
            continue
        for found in sorted(path.rglob("*")):
            if found.is_file() and not SKIPPED_DIRS & set(found.relative_to(root).parts):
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
    found = [mark("stop", " ", 31), mark("Stop", "-", 27), mark("ISSUE", " ", 12),
             mark("issue", "-", 11), f"({mark('stop', ' ', 5)})", mark("stop", " ", 3) + ".",
             f"a {mark('CI', ' ', 'run')}'s launcher", f"in {mark('CI', ' ', 'runs')}"]
    for text in found:
        assert HISTORY.search(text), text
    for text in ("the run stops", "stop N", "issue N", "non" + mark("stop", " ", 3), "stops 3",
                 "stop: 3", "re" + mark("issue", " ", 4), ".ci/run", "CI-free", "CI: run it"):
        assert not HISTORY.search(text), text


def test_the_check_reads_every_place_and_reports_path_and_line(tmp_path):
    (tmp_path / "docs").mkdir()
    doc_line = f"as measured in {mark('stop', ' ', 30)}"
    code_line = f"# see {mark('issue', '-', 12)}"
    (tmp_path / "docs" / "a.md").write_text(f"fine\n{doc_line}\n")
    (tmp_path / "uvg_ros" / "__pycache__").mkdir(parents=True)
    (tmp_path / "uvg_ros" / "__pycache__" / "m.pyc").write_bytes(
        mark("issue", " ", 1).encode() + b" \xff\xfe")
    (tmp_path / "uvg_ros" / "m.py").write_text(f"{code_line}\n")
    (tmp_path / "README.md").write_text(mark("Issue", " ", 3) + "\n")
    (tmp_path / "elsewhere.md").write_text(mark("stop", " ", 4) + "\n")  # not a product place
    assert history_hits(tmp_path) == [f"uvg_ros/m.py:1: {code_line}", f"docs/a.md:2: {doc_line}",
                                      f"README.md:1: {mark('Issue', ' ', 3)}"]


def test_the_product_carries_no_work_log_numbers():
    hits = history_hits()
    assert not hits, (f"{len(hits)} lines name a stop or issue number (say what is true "
                      "now; history goes in commit messages, dated figures in docs/perf/):\n"
                      + "\n".join(hits))
