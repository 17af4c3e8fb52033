"""/tf and /robot_description of a run, from its bag: what Foxglove's 3D panel and RViz
show the robot from.

One ``uvg-ros run`` of config/uvg.yaml for 1 step. Every /tf message carries the link
frames (``frames.link_transforms``) of the recorded state with its stamp (the state's,
as /joint_states has), and the bag has one /robot_description, the design's URDF
(``urdf.urdf_text``), recorded with its publisher's latched QoS.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from run_support import run_stack

from uvg_ros.model import frames
from uvg_ros.model import params as params_mod
from uvg_ros.model.urdf import urdf_text
from uvg_ros.ros import rosenv, topics
from uvg_ros.ros.bag import BagReader

REPO = Path(__file__).resolve().parents[1]
UVG = REPO / "config" / "uvg.yaml"


def stamp(t) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("frames") / "run.mcap"
    domain = rosenv.free_domain_id()
    try:
        run_stack(UVG, 1, path, domain)
    finally:
        rosenv.release_domain_id(domain)
    return path


def test_tf_carries_the_link_frames_of_the_recorded_states(bag):
    design = params_mod.load(REPO / "config" / "biped.yaml")
    skeleton = frames.Skeleton.from_params(design)
    reader = BagReader(bag)
    states = {stamp(s.header.stamp): s for m in reader.messages([topics.BIPED_STATE_BATCH.name])
              for s in m.message.states}
    tf = [m.message for m in reader.messages([topics.TF.name])]
    joint_stamps = [stamp(m.message.header.stamp)
                    for m in reader.messages([topics.JOINT_STATES.name])]
    assert len(tf) == len(joint_stamps) > 10
    assert [stamp(msg.transforms[0].header.stamp) for msg in tf] == joint_stamps
    for msg in tf:
        at = stamp(msg.transforms[0].header.stamp)
        expected = frames.link_transforms(skeleton, list(states[at].position))
        got = [(t.header.frame_id, t.child_frame_id,
                (t.transform.translation.x, t.transform.translation.y,
                 t.transform.translation.z),
                (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                 t.transform.rotation.w)) for t in msg.transforms]
        assert {stamp(t.header.stamp) for t in msg.transforms} == {at}
        assert [g[:2] for g in got] == [(e.parent, e.child) for e in expected]
        for g, e in zip(got, expected, strict=True):
            # the same float64 arithmetic on the same q: equal but for the last bits
            assert g[2] == pytest.approx(e.translation, abs=1e-12)
            assert g[3] == pytest.approx(e.rotation, abs=1e-12)


def test_robot_description_is_the_designs_urdf_once_and_latched(bag):
    design = params_mod.load(REPO / "config" / "biped.yaml")
    reader = BagReader(bag)
    got = [m.message.data for m in reader.messages([topics.ROBOT_DESCRIPTION.name])]
    assert got == [urdf_text(design)]
    offered = yaml.safe_load(reader.info.channels[topics.ROBOT_DESCRIPTION.name][1]
                             .get("offered_qos_profiles", "[]"))
    assert offered and all(p["durability"] in (1, "transient_local") for p in offered), offered


def test_every_split_of_a_bag_directory_opens_with_the_robot_description(tmp_path):
    """The recorder's bag directory repeats /robot_description (sent once, latched) at the
    start of each split, so a split opened alone still shows the robot; other topics are
    not repeated."""
    from uvg_ros.ros.bag import BagDirWriter

    writer = BagDirWriter(tmp_path / "bag", split_duration=1.0,
                          repeated=(topics.ROBOT_DESCRIPTION.name,))
    writer.add_topic(topics.ROBOT_DESCRIPTION.name, topics.ROBOT_DESCRIPTION.type)
    writer.add_topic(topics.CLOCK.name, topics.CLOCK.type)
    writer.write(topics.ROBOT_DESCRIPTION.name, b"urdf", 0)
    for k in range(5):  # 0.0 .. 2.0 s: three splits
        writer.write(topics.CLOCK.name, b"clock%d" % k, k * 500_000_000)
    writer.close()
    splits = sorted((tmp_path / "bag").glob("*.mcap"))
    assert len(splits) == 3
    for split in splits:
        first = next(BagReader(split).messages(decode=False))
        assert (first.topic, first.data) == (topics.ROBOT_DESCRIPTION.name, b"urdf")
        assert sum(m.topic == topics.CLOCK.name
                   for m in BagReader(split).messages(decode=False)) in (1, 2)
    assert BagReader(tmp_path / "bag").info.counts[topics.ROBOT_DESCRIPTION.name] == 3
