"""world.recorder's schemas against the wire, and world.marker_svg's geometry
(no DDS): every recorded type's `ros2msg` schema, handed to the independent
`mcap-ros2-support` decoder, decodes the CDR bytes the Cyclone peer sends."""

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory

from world import marker_svg
from world import recorder
from world import ros_types as rt


def _samples():
    marker = rt.Marker(ns="remote/path", id=3, type=rt.Marker.LINE_STRIP,
                       points=[rt.Point(1.0, 2.0, 3.0), rt.Point(-1.0, 0.5, 0.25)],
                       color=rt.ColorRGBA(0.1, 0.2, 0.3, 0.4), text="goal 2: 97 %",
                       texture=rt.CompressedImage(format="png", data=[1, 2, 3]))
    return {
        "/robot/joint_states": rt.JointState(name=["a", "b"], position=[0.5, -0.25]),
        "/robot/limb/right/joint_command": rt.JointCommand(mode=1, command=[0.1], names=["x"]),
        "/teleop/heartbeat": rt.Header(stamp=rt.Time(5, 6), frame_id="op/3;m"),
        "/hsmm/model": rt.HsmmModel(model_id="m", revision=9, means=[1.0, 2.0],
                                    transition_from=[0], goal_names=["A"]),
        "/remote/markers": rt.MarkerArray(markers=[marker, rt.Marker(action=3)]),
        "/remote/status": rt.RemoteStatus(mode=2, reason="autonomous", goal_state=4),
        "/remote/goal": rt.Int32(-1),
        "/operator/recording": rt.Bool(True),
        "/operator/demonstration": rt.JointTrajectory(
            joint_names=["j"], points=[rt.JointTrajectoryPoint(
                positions=[0.5], time_from_start=rt.Duration(1, 2))]),
    }


def test_every_schema_decodes_what_cyclone_sends():
    buf = io.BytesIO()
    w = Writer(buf)
    w.start(profile="ros2")
    samples = _samples()
    for k, (topic, sample) in enumerate(samples.items()):
        cls = recorder.TOPICS[topic][0]
        assert type(sample) is cls
        sid = w.register_schema(recorder.ros_name(cls), "ros2msg", recorder.schema(cls).encode())
        cid = w.register_channel(topic, "cdr", sid)
        w.add_message(cid, log_time=k, publish_time=k, data=sample.serialize())
    w.finish()
    buf.seek(0)
    got = {c.topic: m for _, c, _, m in make_reader(
        buf, decoder_factories=[DecoderFactory()]).iter_decoded_messages()}
    assert set(got) == set(samples)
    assert got["/robot/joint_states"].position == [0.5, -0.25]
    assert got["/teleop/heartbeat"].frame_id == "op/3;m"
    assert got["/hsmm/model"].revision == 9 and got["/hsmm/model"].goal_names == ["A"]
    m = got["/remote/markers"].markers
    assert [(p.x, p.y, p.z) for p in m[0].points] == [(1.0, 2.0, 3.0), (-1.0, 0.5, 0.25)]
    assert m[0].text == "goal 2: 97 %" and m[1].action == 3
    assert abs(m[0].color.a - 0.4) < 1e-7 and list(m[0].texture.data) == [1, 2, 3]
    assert got["/remote/status"].reason == "autonomous" and got["/remote/status"].goal_state == 4
    assert got["/operator/demonstration"].points[0].time_from_start.nanosec == 2


def test_schema_names_and_sections():
    assert recorder.ros_name(rt.MarkerArray) == "visualization_msgs/msg/MarkerArray"
    text = recorder.schema(rt.JointState)
    assert text.startswith("std_msgs/Header header\nstring[] name\nfloat64[] position\n")
    assert text.count("MSG: ") == 2  # Header, Time


def test_a_projected_ellipsoid_is_the_block_of_its_shape():
    # An ellipsoid of diameters (0.4, 0.2, 0.1) turned 90 degrees about z:
    # seen from above its long axis lies along y.
    s = 0.5 ** 0.5
    m = rt.Marker(type=rt.Marker.SPHERE, scale=rt.Vector3(0.4, 0.2, 0.1),
                  pose=rt.Pose(rt.Point(1.0, 2.0, 3.0), rt.Quaternion(0.0, 0.0, s, s)))
    c, (major, minor), angle = marker_svg.projected_ellipse(m, [0, 1])
    assert np.allclose(c, [1.0, 2.0]) and major == pytest.approx(0.2) and minor == pytest.approx(0.1)
    assert abs(abs(angle) - 90) < 1e-6
    _, (major, minor), _ = marker_svg.projected_ellipse(m, [0, 2])
    assert major == pytest.approx(0.1) and minor == pytest.approx(0.05)


def test_deleteall_clears_what_was_shown():
    a = rt.MarkerArray(markers=[rt.Marker(ns="a", id=1), rt.Marker(ns="a", id=2)])
    b = rt.MarkerArray(markers=[rt.Marker(action=rt.Marker.DELETEALL), rt.Marker(ns="b", id=1)])
    assert set(marker_svg.visible([a])) == {("a", 1), ("a", 2)}
    assert set(marker_svg.visible([a, b])) == {("b", 1)}
