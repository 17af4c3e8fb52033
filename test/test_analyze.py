"""``uvg-ros analyze`` on recordings that lack a topic, into a closed pipe, on a directory.

One short run of the graph (the compass scenario of graph_support.py: recorder, COT
monitor, stand-in UVG controller, simulator; 3 steps, loopback DDS on a private domain)
is recorded once; the partial bags are copies of it without one topic, written with the
project's BagWriter (the recorder's counts then do not list the topic either, as when
the recorder was not told to record it).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from graph_support import (
    COMPASS,
    STEPS,
    VIEWS,
    Graph,
    check_recorded_counts,
    compass_scenario,
    write_params,
)

from uvg_ros.cli.main import main
from uvg_ros.io.jsonsafe import plain
from uvg_ros.metrics.cot_stream import CotStream
from uvg_ros.ros import analyze as analyze_mod
from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BIPED_METADATA, BagReader, BagWriter, recover, state_batch

REPO = Path(__file__).resolve().parents[1]
BS, AE, GE, CR, SS = ("/biped_state", "/applied_effort", "/gait_events", "/cot_report",
                      "/sim_status")
BB = "/biped_state_batch"
JS = "/joint_states"


def _record(tmp: Path, domain: int) -> Path:
    """A bag of a 3-step lockstep run of the compass scenario (as test_nodes_graph.py)."""
    _, q0, dq0, stance = compass_scenario()
    bag = tmp / "full.mcap"
    params = write_params(tmp / "run.yaml", COMPASS, q0, dq0, stance, bag,
                          wait_for_subscribers=["/biped_state=1", "/biped_state_batch=2",
                                                *VIEWS, "/gait_events=2", "/sim_status=1",
                                                "/clock=1"],
                          # the 3-step compass run takes well under 0.5 s of wall time
                          # now: periodic statuses every 0.1 s so the cuts below find one
                          status_period=0.1)
    g = Graph(tmp, domain)
    try:
        for name in ("recorder", "cot_monitor"):
            g.node(name, params)
        g.start("controller", [str(REPO / "test" / "graph_support.py")], params)
        g.node("biped_sim", params)
        assert g.wait("biped_sim") == 0, g.log("biped_sim")
    finally:
        g.close()
    assert g.procs["recorder"].returncode == 0, g.log("recorder")
    check_recorded_counts(bag)  # every message sent is in it: the tests' ground truth
    return bag


@pytest.fixture(scope="module")
def full_bag(tmp_path_factory):
    domain = rosenv.free_domain_id()
    try:
        yield _record(tmp_path_factory.mktemp("analyze"), domain)
    finally:
        rosenv.release_domain_id(domain)


def copy_message(reader: BagReader, writer, m) -> None:
    """Write ``m`` (read undecoded from ``reader``) into ``writer``, declaring its topic
    with the same type and hash the first time."""
    if not writer.has_topic(m.topic):
        kind, meta = reader.info.channels[m.topic]
        writer.add_topic(m.topic, kind, hash_string=meta.get("topic_type_hash", ""))
    writer.write(m.topic, m.data, m.log_time, m.publish_time, m.sequence)


def copy_bag(reader: BagReader, writer, skip_metadata: str = "") -> None:
    """Every metadata record but ``skip_metadata`` and every message of ``reader``
    into ``writer``, which is closed."""
    for name, meta in reader.info.metadata.items():
        if name != skip_metadata:
            writer.add_metadata(name, meta)
    for m in reader.messages(decode=False):
        copy_message(reader, writer, m)
    writer.close()


def without(bag: Path, topic: str, out: Path, *, keep_count: bool = False) -> Path:
    """A copy of ``bag`` without the messages of ``topic``; the recorder's counts keep
    its entry only with ``keep_count`` (recorded, but nothing arrived)."""
    reader = BagReader(bag)
    writer = BagWriter(out)
    for name, meta in reader.info.metadata.items():
        writer.add_metadata(name, {k: v for k, v in meta.items()
                                   if keep_count or k != f"received {topic}"})
    for m in reader.messages(decode=False):
        if m.topic != topic:
            copy_message(reader, writer, m)
    writer.close()
    assert topic not in BagReader(out).info.counts
    return out


def killed_copy(bag: Path, out: Path, flushed: int) -> list:
    """A copy of ``bag`` as a recorder killed mid-run leaves it: its first ``flushed``
    messages written and flushed (a complete chunk), the rest written into the open
    chunk, then the process gone (file closed without the writer's finish: no summary,
    no footer, the open chunk never reached the file). Returns the flushed messages."""
    reader = BagReader(bag)
    writer = BagWriter(out, chunk_size=1 << 30)  # chunks end only at the flush
    writer.add_metadata(BIPED_METADATA, reader.info.metadata[BIPED_METADATA])
    kept = []
    for i, m in enumerate(reader.messages(decode=False)):
        copy_message(reader, writer, m)
        if i < flushed:
            kept.append(m)
        if i + 1 == flushed:
            writer.flush()
    writer._file.close()  # killed: no finish
    return kept


def _cli(capsys, *argv):
    code = main(["analyze", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------------ full bag
def test_the_full_recording_has_every_figure(capsys, full_bag):
    code, out, err = _cli(capsys, full_bag, "--json")
    assert (code, err) == (0, "")
    r = json.loads(out)
    assert r["missing_topics"] == [] and r["unavailable"] == []
    assert r["steps"] == STEPS and r["status"] == "done" and r["end_event"] == "done"
    # The recomputed COT is the monitor's, to the bit (same CotStream on the same samples).
    assert r["cot"] == r["monitor_cot"] and r["monitor_max_abs_diff"] == 0.0
    # UVG at a* replicates the -3 deg slope: COT near sin 3 deg (paper §IV.B), within 5 %.
    assert r["cot"] == pytest.approx(math.sin(math.radians(3.0)), rel=0.05)
    assert r["energy_j"] > 0 and r["distance_m"] > 0 and len(r["per_step"]) == STEPS


# ------------------------------------------------------------------ older recordings
HELD_FIELDS = ("effort_name", "effort", "effort_stamp")


def per_state_copy(bag: Path, out: Path, keep_batches: bool = False) -> Path:
    """``bag`` as the recorder wrote it before the states came in batches: each state of
    /biped_state_batch as a /biped_state message of its own (the batches too with
    ``keep_batches``: a recorder asked for both)."""
    from mcap_ros2._dynamic import serialize_dynamic

    from uvg_ros.ros.bag import message_definition

    kind = "uvg_ros_msgs/msg/BipedState"
    encode = serialize_dynamic(kind, message_definition(kind))["uvg_ros_msgs/BipedState"]
    fields = ("header", "seq", "stance_leg", "name", "position", "velocity", "effort_name",
              "effort", "effort_stamp")
    reader, writer = BagReader(bag), BagWriter(out)
    for name, meta in reader.info.metadata.items():
        writer.add_metadata(name, meta)
    for m in reader.messages():
        if m.topic != BB or keep_batches:
            copy_message(reader, writer, m)
        if m.topic == BB:
            writer.add_topic(BS, kind)
            for state in m.message.states:
                writer.write(BS, encode({f: getattr(state, f) for f in fields}), m.log_time,
                             m.publish_time)
    writer.close()
    return out


def legacy_copy(bag: Path, out: Path, applied: bool = True) -> Path:
    """``bag`` as the recorder wrote it before /biped_state carried the torques held (and
    before the batches): its states as /biped_state messages in the older BipedState
    schema (no ``effort*`` fields), the torques held from each state on as
    /applied_effort (an EffortCommand stamped with that state; none with ``applied``
    False, a recording that lacks the topic)."""
    from mcap_ros2._dynamic import serialize_dynamic
    from rclpy.serialization import serialize_message
    from uvg_ros_msgs.msg import EffortCommand

    from uvg_ros.ros.bag import message_definition

    kind = "uvg_ros_msgs/msg/BipedState"
    lines = message_definition(kind).split("\n")
    legacy = "\n".join(line for line in lines
                        if line.split("#")[0].split()[1:2] not in ([f] for f in HELD_FIELDS))
    assert legacy.count("\n") == message_definition(kind).count("\n") - 3
    encode = serialize_dynamic(kind, legacy)["uvg_ros_msgs/BipedState"]
    reader, writer = BagReader(bag), BagWriter(out)
    for name, meta in reader.info.metadata.items():
        writer.add_metadata(name, meta)
    # The older schema under the same type name (a test reaches into the writer for it).
    writer._schemas[kind] = writer._writer.register_schema(name=kind, encoding="ros2msg",
                                                           data=legacy.encode())
    for m in reader.messages():
        if m.topic != BB:
            copy_message(reader, writer, m)
            continue
        for msg in m.message.states:
            writer.add_topic(BS, kind)
            fields = {f: getattr(msg, f) for f in ("header", "seq", "stance_leg", "name",
                                                    "position", "velocity")}
            writer.write(BS, encode(fields), m.log_time, m.publish_time)
            if applied and len(msg.effort):
                held = EffortCommand(name=list(msg.effort_name), effort=list(msg.effort),
                                     controller="applied")
                held.header.stamp.sec = msg.effort_stamp.sec
                held.header.stamp.nanosec = msg.effort_stamp.nanosec
                writer.add_topic(AE, "uvg_ros_msgs/msg/EffortCommand")
                writer.write(AE, serialize_message(held), m.log_time, m.publish_time)
    writer.close()
    return out


def test_an_older_recording_with_applied_effort_gives_the_same_figures(full_bag, tmp_path):
    legacy = legacy_copy(full_bag, tmp_path / "legacy.mcap")
    first = next(BagReader(legacy).messages([BS])).message
    assert not any(hasattr(first, f) for f in HELD_FIELDS)  # the older schema, decoded
    new, old = analyze_mod.analyze(full_bag), analyze_mod.analyze(legacy)
    assert old["missing_topics"] == [] and old["messages"][AE] > 0
    for figure in ("cot", "energy_j", "distance_m", "per_step", "torque_range_nm",
                   "monitor_max_abs_diff", "steps", "speed_mps"):
        assert old[figure] == new[figure], figure


ALL_FIGURES = ("cot", "energy_j", "distance_m", "per_step", "torque_range_nm",
               "monitor_max_abs_diff", "steps", "speed_mps", "sim_time_s", "end_event")


@pytest.mark.parametrize("keep_batches", [False, True])
def test_states_one_per_message_give_the_same_figures_as_batches(full_bag, tmp_path,
                                                                  keep_batches):
    """A recording of /biped_state (before the batches, or a recorder asked for it) gives
    the figures of the batches; with both, each state counts once (its stamp)."""
    bag = per_state_copy(full_bag, tmp_path / "per_state.mcap", keep_batches)
    info = BagReader(bag).info
    assert info.counts[BS] == sum(len(m.message.states)
                                  for m in BagReader(full_bag).messages([BB]))
    assert (BB in info.counts) == keep_batches
    new, old = analyze_mod.analyze(full_bag), analyze_mod.analyze(bag)
    assert old["missing_topics"] == [] and new["missing_topics"] == []
    for figure in ALL_FIGURES:
        assert old[figure] == new[figure], figure


# ------------------------------------------------------------------ missing topics
def test_no_applied_effort_in_an_older_recording_makes_cot_unavailable(capsys, full_bag,
                                                                         tmp_path):
    bag = legacy_copy(full_bag, tmp_path / "no_effort.mcap", applied=False)
    code, out, err = _cli(capsys, bag, "--json")
    assert code == analyze_mod.PARTIAL == 3
    assert err == (f"uvg-ros: warning: {bag}: no /applied_effort messages; unavailable: "
                   "cot, energy_j, distance_m, per_step, monitor_max_abs_diff, "
                   "torque_range_nm\n")
    r = json.loads(out)
    assert r["missing_topics"] == [AE]
    for figure in ("cot", "energy_j", "distance_m", "per_step", "torque_range_nm",
                   "monitor_max_abs_diff"):
        assert r[figure] is None, figure
    # What does not need the torques is still there: steps, speed, the monitor's COT.
    assert r["steps"] == STEPS and r["speed_mps"] > 0 and r["monitor_cot"] > 0

    code, out, err2 = _cli(capsys, bag)
    assert code == 3 and err2 == err
    assert "COT unavailable" in out and "energy unavailable over unavailable" in out
    assert "motor torques unavailable" in out and "0.00000" not in out


def test_no_gait_events_makes_steps_unavailable(capsys, full_bag, tmp_path):
    bag = without(full_bag, GE, tmp_path / "no_events.mcap")
    code, out, err = _cli(capsys, bag, "--json")
    assert code == 3
    assert err == (f"uvg-ros: warning: {bag}: no /gait_events messages; unavailable: "
                   "steps, end_event, speed_mps, cot, energy_j, distance_m, per_step, "
                   "monitor_max_abs_diff\n")
    r = json.loads(out)
    assert r["steps"] is None and r["end_event"] is None and r["cot"] is None
    code, out, _ = _cli(capsys, bag)
    assert code == 3 and "steps unavailable" in out and "0 steps" not in out


@pytest.mark.parametrize("topic", [BB, GE, CR, SS])
def test_a_missing_topic_nulls_exactly_its_figures(capsys, full_bag, tmp_path, topic):
    full = analyze_mod.analyze(full_bag)
    bag = without(full_bag, topic, tmp_path / "partial.mcap")
    code, out, err = _cli(capsys, bag, "--json")
    assert code == 3
    assert err.count("\n") == 1 and err.startswith(f"uvg-ros: warning: {bag}: no {topic} ")
    r = json.loads(out)
    # The compass gait has no torso: its torso range is None in any bag, not unavailable.
    expected = [f for f, needs in analyze_mod.NEEDS.items()
                if topic in needs and f != "torso_range_deg"]
    assert r["unavailable"] == expected and expected
    for figure in analyze_mod.NEEDS:
        if figure in expected:
            assert r[figure] is None, figure
        else:
            assert r[figure] == plain(full[figure]), figure

    code, out2, err2 = _cli(capsys, bag, "--json", "--allow-partial")
    assert (code, out2, err2) == (0, out, err)


def test_a_recorded_topic_that_stayed_empty_is_not_missing(capsys, full_bag, tmp_path):
    # The recorder subscribed to /cot_report and got nothing (a run without a completed
    # step): nothing is missing, there is just no monitor figure.
    bag = without(full_bag, CR, tmp_path / "quiet_monitor.mcap", keep_count=True)
    code, out, err = _cli(capsys, bag, "--json")
    assert (code, err) == (0, "")
    r = json.loads(out)
    assert r["missing_topics"] == [] and r["monitor_cot"] is None and r["cot"] > 0


# ----------------------------------------------------------------- pipes and paths
def _cli_process(*argv):
    return [sys.executable, "-m", "uvg_ros.cli", "analyze", *map(str, argv)]


@pytest.mark.parametrize("json_flag", [["--json"], []], ids=["json", "text"])
def test_a_closed_pipe_ends_quietly_with_141(full_bag, json_flag):
    read_end, write_end = os.pipe()
    os.close(read_end)  # closed before the first byte: every write fails with EPIPE
    proc = subprocess.Popen(_cli_process(full_bag, *json_flag), stdout=write_end,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    os.close(write_end)
    try:
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert (proc.returncode, err) == (128 + signal.SIGPIPE, "")


def test_head_of_the_json_output(full_bag):
    script = " ".join(_cli_process(full_bag, "--json")) + " | head -c 10"
    done = subprocess.run(["bash", "-o", "pipefail", "-c", script], capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert done.stdout == '{"bag": "/' and "Traceback" not in done.stderr
    # 0 when the whole object fitted in the pipe before head left, else 141.
    assert done.returncode in (0, 141) and done.stderr == ""


def test_a_directory_gets_its_own_message(capsys, tmp_path):
    code, out, err = _cli(capsys, tmp_path)
    assert (code, out) == (2, "")
    assert err == (f"uvg-ros: error: {tmp_path}: not a bag directory (no metadata.yaml, no "
                   ".mcap file)\n")
    code, _, err = _cli(capsys, tmp_path / "none.mcap")
    assert code == 2 and err == f"uvg-ros: error: {tmp_path / 'none.mcap'}: no such file\n"


def test_plots_of_a_bag_without_torques_are_the_phase_portrait_only(full_bag, tmp_path):
    bag = legacy_copy(full_bag, tmp_path / "no_effort.mcap", applied=False)
    written = analyze_mod.plot(analyze_mod.analyze(bag), tmp_path / "plots")
    assert [p.name for p in written] == ["phase.png"]
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["phase.png"]


def test_a_bag_directory_is_analysed_as_its_single_file(capsys, full_bag, tmp_path):
    """The same messages in a bag directory (split every 0.1 s of receive time) give
    the same figures as the one file."""
    from uvg_ros.ros.bag import BagDirWriter

    reader, out = BagReader(full_bag), tmp_path / "as_dir"
    copy_bag(reader, BagDirWriter(out, split_duration=0.1))
    assert len(list(out.glob("*.mcap"))) > 1
    single, split = (plain(analyze_mod.analyze(p), skip_private=True) for p in (full_bag, out))
    assert {k: v for k, v in split.items() if k != "bag"} == {
        k: v for k, v in single.items() if k != "bag"}
    code, _, err = _cli(capsys, out)
    assert (code, err) == (0, "")


# ------------------------------------------------------------- damaged recordings
def test_a_killed_recorders_bag_is_analysed_up_to_its_last_flush(capsys, full_bag,
                                                                  tmp_path):
    total = sum(BagReader(full_bag).info.counts.values())
    # Half the messages, or up to the first state batch, COT report, periodic status or
    # heelstrike if that came later: the recorder's arrival order varies from run
    # to run, a fast run of ~1 s wall sees its first 0.5 s status late in it, and when the
    # recorder falls behind it takes each topic's queue in turn (a loaded run has had the
    # first heelstrike, at 0.58 s of 1.74 s simulated, at message 889 of 1415).
    topics = [m.topic for m in BagReader(full_bag).messages(decode=False)]
    first_batch, first_report, first_status = (topics.index(BB), topics.index(CR),
                                                topics.index(SS))
    first_strike = next(i for i, m in enumerate(BagReader(full_bag).messages())
                        if m.topic == GE and m.message.event == "heelstrike")
    bag = tmp_path / "killed.mcap"
    kept = killed_copy(full_bag, bag, max(total // 2, first_batch + 1, first_report + 1,
                                          first_status + 1, first_strike + 1))
    counts = {}
    for m in kept:
        counts[m.topic] = counts.get(m.topic, 0) + 1
    strikes = sum(1 for m in BagReader(bag).messages([GE]) if m.message.event == "heelstrike")
    # Half the run: its first step, a periodic status, no end (event, final status).
    assert 0 < strikes < STEPS and set(counts) >= {BB, JS, GE, CR, SS}

    code, out, err = _cli(capsys, bag, "--json")
    r = json.loads(out)
    assert (code, err) == (0, "")
    assert (r["truncated"], r["problem"]) == (True, "no footer (the writer did not finish)")
    assert r["messages"] == counts and r["missing_topics"] == []
    assert (r["steps"], r["status"], r["end_event"]) == (strikes, "running", None)
    assert r["cot"] > 0 and len(r["per_step"]) == strikes
    code, out, _ = _cli(capsys, bag)
    assert code == 0 and ("  TRUNCATED: analysed up to the last complete message (no "
                          "footer (the writer did not finish))") in out.splitlines()

    # Recovered: a complete file with exactly the flushed messages, read by rosbags too.
    result = recover(bag, tmp_path / "fixed.mcap")
    fixed = BagReader(tmp_path / "fixed.mcap").info
    assert not fixed.truncated and fixed.counts == counts == result["counts"]
    assert fixed.metadata["uvg_ros_recovered"] == {
        "source": str(bag), "problem": "no footer (the writer did not finish)"}
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "fixed.mcap"]) as reader:
        # (rosbags orders by time, the recorder's file by arrival)
        assert sorted(bytes(raw) for _, _, raw in reader.messages()) == sorted(
            m.data for m in kept)
    again = analyze_mod.analyze(tmp_path / "fixed.mcap")
    assert again["steps"] == strikes and again["cot"] == r["cot"]


def test_bag_recover_prints_one_line_and_refuses_to_overwrite(full_bag, tmp_path):
    bag = tmp_path / "killed.mcap"
    kept = killed_copy(full_bag, bag, 100)
    states = sum(1 for m in kept if m.topic == JS)

    def bag_cli(*argv):
        return subprocess.run([sys.executable, "-m", "uvg_ros.cli", "bag", *map(str, argv)],
                              capture_output=True, text=True, timeout=120,
                              stdin=subprocess.DEVNULL)

    done = bag_cli("recover", bag)
    out = tmp_path / "killed.recovered.mcap"
    assert (done.returncode, done.stderr) == (0, "")
    assert done.stdout == (f"{out}: recovered 100 messages ({states} on /joint_states) of "
                           f"{bag}; it ended in no footer (the writer did not finish)\n")
    done = bag_cli("recover", bag)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == f"uvg-ros: error: {out}: exists already; give another --output\n"
    done = bag_cli("recover", tmp_path / "none.mcap", "--output", tmp_path / "x.mcap")
    assert (done.returncode, done.stderr) == (
        2, f"uvg-ros: error: {tmp_path / 'none.mcap'}: no such file\n")
    assert not (tmp_path / "x.mcap").exists()


def test_a_bag_without_the_biped_design_says_how_to_give_it(capsys, full_bag, tmp_path):
    reader = BagReader(full_bag)
    bag = tmp_path / "no_design.mcap"
    copy_bag(reader, BagWriter(bag), skip_metadata=BIPED_METADATA)
    code, out, err = _cli(capsys, bag)
    assert (code, out) == (2, "")
    assert err == (f"uvg-ros: error: {bag}: the bag holds no biped design (metadata "
                   "uvg_ros_biped); give it with --biped FILE\n")
    code, out, err = _cli(capsys, bag, "--json", "--biped", COMPASS)
    assert (code, err) == (0, "")
    assert json.loads(out)["cot"] == analyze_mod.analyze(full_bag)["cot"]


def test_a_file_that_is_not_mcap_gets_one_line(capsys, tmp_path):
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    code, out, err = _cli(capsys, text)
    assert (code, out, err) == (2, "", f"uvg-ros: error: {text}: not an MCAP file\n")


@pytest.mark.parametrize("json_flag", [["--json"], []], ids=["json", "text"])
def test_a_plot_that_fails_comes_after_the_results(capsys, full_bag, tmp_path, json_flag):
    plots = tmp_path / "plots"
    (plots / "phase.png").mkdir(parents=True)  # the first figure cannot be saved there
    code, out, err = _cli(capsys, full_bag, "--plot", plots, *json_flag)
    assert code == 2
    assert err == f"uvg-ros: error: --plot {plots}: cannot write phase.png (Is a directory)\n"
    if json_flag:
        assert json.loads(out)["plots"] == [str(plots / f"{name}.png")
                                            for name in ("phase", "torques", "power")]
    else:
        assert out.startswith(f"{full_bag}: ") and "speed " in out and "wrote" not in out


# ------------------------------------------------------------ reading the state batches
def _figures(result: dict) -> tuple:
    series = result["_series"]
    return (json.dumps(plain(result, skip_private=True), sort_keys=True),
            {k: np.asarray(v) for k, v in series.items() if k != "names"})


def test_state_batches_read_from_their_bytes_give_what_the_generic_decoder_gives(
        full_bag, monkeypatch):
    """bag.state_batch reads /biped_state_batch from its CDR bytes: every figure and
    every series equals what the generic (mcap_ros2) decoding of the same bag gives."""
    first = next(BagReader(full_bag).messages([BB]))
    mine = state_batch.read(first.data)
    assert len(mine) == len(first.message.states) >= 1
    assert state_batch.matches(mine, first.message)
    assert analyze_mod._batches_read_directly(BagReader(full_bag))
    direct_json, direct_series = _figures(analyze_mod.analyze(full_bag))
    monkeypatch.setattr(analyze_mod, "_batches_read_directly", lambda reader: False)
    generic_json, generic_series = _figures(analyze_mod.analyze(full_bag))
    assert direct_json == generic_json
    assert direct_series.keys() == generic_series.keys()
    for key, values in direct_series.items():
        assert np.array_equal(values, generic_series[key]), key


def test_a_state_batch_of_another_layout_is_not_read_as_this_one(full_bag):
    """The direct reading is used only when it agrees with the generic decoder: one
    number that differs, or bytes beyond the layout's end, and it is refused."""
    first = next(BagReader(full_bag).messages([BB]))
    mine = state_batch.read(first.data)
    stamp, names, q, *rest = mine[0]
    changed = q.copy()
    changed[2] += 1e-12
    assert not state_batch.matches([(stamp, names, changed, *rest), *mine[1:]],
                                   first.message)
    assert not state_batch.matches(mine[1:], first.message)
    with pytest.raises(ValueError, match="not a BipedStateBatch"):
        state_batch.read(first.data + b"\0" * 8)


def test_every_state_batch_read_as_arrays_is_what_the_generic_decoder_gives(full_bag):
    """Each /biped_state_batch of a real recording read by state_batch.read_arrays
    (the fixed-stride view for all but the run's first batch, whose first state holds
    no torques yet), and all of them by one Collector, equal the generic decoding of
    the same messages, field by field."""
    messages = list(BagReader(full_bag).messages([BB]))
    collector = state_batch.Collector()
    for m in messages:
        assert state_batch.batch_matches(state_batch.read_arrays(m.data), m.message)
        collector.add(m.data)
    states = [s for m in messages for s in m.message.states]
    batches = collector.batches()
    assert sum(len(b.stamps) for b in batches) == len(states)
    for batch in batches:
        for k, place in enumerate(batch.order):
            state = states[place]
            stamp = state.header.stamp
            assert batch.stamps[k] == stamp.sec * 1_000_000_000 + stamp.nanosec
            assert np.array_equal(batch.position[k], state.position)
            assert np.array_equal(batch.velocity[k], state.velocity)
            assert np.array_equal(batch.effort[k] if batch.has_effort[k] else [],
                                  state.effort)


def test_a_state_of_other_names_inside_a_batch_is_not_read_as_the_first(full_bag):
    """The fixed-stride view holds only while every state's names and lengths are the
    first's: a batch with one name changed in a later state is read state by state,
    which finds the names differ."""
    m = list(BagReader(full_bag).messages([BB], decode=False))[1]
    first = state_batch.read(m.data)
    assert len(first) >= 3 and first[2][1][0] == "hip_x"
    at = m.data.index(b"hip_x", m.data.index(b"hip_x", m.data.index(b"hip_x") + 1) + 1)
    changed = m.data[:at] + b"hop_x" + m.data[at + 5:]  # the third state's first name
    assert state_batch.read(changed)[2][1][0] == "hop_x"
    with pytest.raises(ValueError, match="different names"):
        state_batch.read_arrays(changed)


def test_a_complete_file_walked_by_chunks_gives_what_mcaps_reader_gives(full_bag,
                                                                       monkeypatch):
    """bag.reader walks a complete file's chunks itself (messages of channels not asked
    for skipped unread): every message, all topics or some, equals what mcap's stream
    reader gives, in the same order."""
    from uvg_ros.ros.bag.reader import McapFile

    def listed(topics):
        return [(m.topic, m.type, m.log_time, m.publish_time, m.sequence, m.data)
                for m in BagReader(full_bag).messages(topics, decode=False)]

    assert not BagReader(full_bag).info.truncated
    walked = {topics: listed(topics) for topics in (None, (BB, GE))}
    monkeypatch.setattr(McapFile, "_chunk_records", lambda self, ids: self._records({}))
    for topics, messages in walked.items():
        assert messages == listed(topics) and messages


def test_analyze_sums_a_real_recording_as_the_monitor_does_one_state_at_a_time(full_bag):
    """The stream analyze feeds in one add_states call gives, on a real recording, the
    reports the monitor's path (one add_state/add_effort per state) gives, to the bit."""
    reader = BagReader(full_bag)
    recorded = analyze_mod._read(reader)
    model = analyze_mod.BipedModel(analyze_mod._design(reader, None))
    names = list(analyze_mod.coordinate_names(model.n))
    batches = recorded.states.batches()
    stamps, q, dq, stance = analyze_mod._distinct_states(batches, names, "", "")
    effort_stamps, tau = analyze_mod._torques(batches, recorded.applied)
    strikes = [e for e in recorded.events if e.event == "heelstrike"]
    many = analyze_mod._cot_stream(model, stamps, q, dq, stance, effort_stamps, tau,
                                   strikes)
    one = CotStream(model)
    for e in strikes:
        one.add_heelstrike(analyze_mod._ns(e.header.stamp), e.step_index, e.hip_x,
                           e.step_period)
    held = dict(zip(effort_stamps.tolist(), tau, strict=True))
    for k, stamp in enumerate(stamps.tolist()):
        one.add_state(stamp, dq[k], q[k, 0], int(stance[k]))
        if stamp in held:
            one.add_effort(stamp, held[stamp])
    one.flush()
    assert len(many.reports) == STEPS and many.samples > 100
    assert many.reports == one.reports
    assert (many.samples, many.lost, many.acc.total_energy) == \
        (one.samples, one.lost, one.acc.total_energy)
