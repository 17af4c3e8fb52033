"""The ROS wing carries no history: no "stop N", "issue N" or CI incident notes in its
code, messages, launch file, parameter files, documents or tests (dated measurements
belong in docs/perf/, without those). Checked on the words themselves, case-insensitive."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: The ROS wing: its package, messages, launch file, parameter files and documents.
FILES = [*sorted((REPO / "uvg_ros" / "ros").rglob("*.py")),
         *sorted((REPO / "msg_defs" / "msg").glob("*.msg")),
         *sorted((REPO / "launch").glob("*.py")),
         REPO / "config" / "uvg.yaml", REPO / "config" / "nmpc.yaml",
         REPO / "docs" / "ros_graph.md", *sorted((REPO / "docs" / "perf").glob("*.md")),
         *(p for pattern in ("test_nodes_*.py", "test_ros_*.py", "test_run_*.py",
                             "test_realtime.py", "test_launch_file.py", "test_live.py",
                             "test_fixed_layout.py", "test_teardown.py", "test_bag_writer.py",
                             "test_analyze.py", "test_common_speed_graph.py",
                             "test_loop_protocol.py", "test_compat.py", "graph_support.py",
                             "run_support.py", "live_client.py")
           for p in sorted((REPO / "test").glob(pattern)) if p.name != Path(__file__).name)]


def history_tokens(text: str) -> list[str]:
    """Each 'stop N', 'stop-N', 'issue N' (N a number) and 'CI run' in ``text``."""
    found = []
    words = text.lower().replace("\n", " ").replace("-", " ").split(" ")
    for word, after in zip(words, words[1:], strict=False):
        number = after.strip(".,;:)'s").isdigit()
        if word.strip("(\"'`") in ("stop", "stops", "issue", "issues") and number:
            found.append(f"{word} {after}")
        if word.strip("(\"'`") == "ci" and after.startswith("run"):
            found.append(f"{word} {after}")
    return found


def test_the_ros_wing_has_no_history_tokens():
    assert len(FILES) > 40  # the globs found the wing
    found = {str(p.relative_to(REPO)): history_tokens(p.read_text()) for p in FILES}
    assert {p: t for p, t in found.items() if t} == {}


def test_the_history_check_finds_each_kind():
    assert history_tokens("until stop 26 it was; issue 13's design; a CI run's launcher, "
                          "stop-31 result") == ["stop 26", "issue 13's", "ci run's",
                                                "stop 31"]
    assert history_tokens("the stop flag, an issue with 2 nodes, CI-free") == []
