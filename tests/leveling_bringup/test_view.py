"""leveling-view against a rig, with a Foxglove WebSocket client written from the protocol.

The client (the ``websockets`` package, subprotocol ``foxglove.sdk.v1``) reads serverInfo
and advertise, subscribes to the scene's channel, takes binary message frames (opcode 1,
u32 subscription id, u64 log time in ns, the payload) and decodes the payload as CDR.
"""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from typing import Any

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import MarkerArray

from cable_rig_sim.node import CableRigSimNode
from leveling_bringup.view import TOPICS, LevelingViewNode, ViewError
from tests.ros_harness import Nodes, namespaced, params

NS = "/cellA"


class Client(threading.Thread):
    """Connects, subscribes to one topic's channel, keeps its frames until told to leave."""

    def __init__(self, url: str, topic: str) -> None:
        super().__init__(daemon=True)
        self.url, self.topic = url, topic
        self.server_info: dict[str, Any] = {}
        self.channels: list[dict[str, Any]] = []
        self.frames: list[tuple[int, int, bytes]] = []
        self.leave = threading.Event()
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            asyncio.run(self._session())
        except BaseException as error:  # reported by the test
            self.error = error

    async def _session(self) -> None:
        import websockets

        async with websockets.connect(self.url, subprotocols=["foxglove.sdk.v1"]) as ws:
            assert ws.subprotocol == "foxglove.sdk.v1"
            while not self.channels:
                msg = json.loads(await ws.recv())
                if msg["op"] == "serverInfo":
                    self.server_info = msg
                elif msg["op"] == "advertise":
                    self.channels = msg["channels"]
            wanted = next(c for c in self.channels if c["topic"] == self.topic)
            await ws.send(
                json.dumps(
                    {"op": "subscribe", "subscriptions": [{"id": 42, "channelId": wanted["id"]}]}
                )
            )
            while not self.leave.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.05)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[0] == 0x01:
                    sub_id, log_time_ns = struct.unpack_from("<IQ", frame, 1)
                    self.frames.append((sub_id, log_time_ns, frame[13:]))


def _xyz(p: Any) -> np.ndarray:
    return np.array([p.x, p.y, p.z])


def test_a_foxglove_client_sees_the_live_scene_and_nothing_is_sent_after_it_leaves(
    ros_context: Any,
) -> None:
    h = Nodes(ros_context, NS)
    rig_params = params(
        {"wall_timer": False, "publish_clock": True, "initial_tilt_deg": [2.0, -1.0]}
    )
    rig = h.add(
        CableRigSimNode(
            context=ros_context, parameter_overrides=rig_params, cli_args=namespaced(NS)
        )
    )
    view = h.add(
        LevelingViewNode(
            context=ros_context, parameter_overrides=params({"port": 0}), cli_args=namespaced(NS)
        )
    )
    scene_topic = f"{NS}/rig/scene"
    client = Client(view.url, scene_topic)
    try:
        h.spin_until(lambda: rig.count_subscribers(scene_topic) >= 1)
        client.start()
        scene_channel = view.channels[scene_topic]
        h.spin_until(lambda: scene_channel.has_sinks() or client.error is not None)
        deadline = time.monotonic() + 20.0
        while len(client.frames) < 3 and client.error is None and time.monotonic() < deadline:
            rig.advance()  # 10 ms of the rig: a scene every 10 steps
            h.drain(2)
            time.sleep(0.002)  # the client's thread reads meanwhile
        assert client.error is None, client.error
        assert len(client.frames) >= 3, view.forwarded
        # Advertised: every topic of the set, under its namespace, with its ros2msg schema.
        advertised = {c["topic"]: c for c in client.channels}
        assert set(advertised) == {f"{NS}/{t}" if not t.startswith("/") else t for t in TOPICS}
        for channel in client.channels:
            assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
        assert "MSG: visualization_msgs/Marker" in advertised[scene_topic]["schema"]
        # The payload is the rig's MarkerArray: legs from the hook to the corners.
        sub_id, _, payload = client.frames[-1]
        assert sub_id == 42
        scene = rig.rig.scene()  # at rest: the same as when it was sent
        markers = deserialize_message(payload, MarkerArray)
        legs = [m for m in markers.markers if m.ns == "legs"]
        for leg, corner in zip(legs, scene.corners_m, strict=True):
            np.testing.assert_allclose(_xyz(leg.points[0]), scene.hook_m, atol=1e-6)
            np.testing.assert_allclose(_xyz(leg.points[1]), corner, atol=1e-6)
        # Other channels were not subscribed: nothing of them was sent.
        assert view.forwarded[f"{NS}/rig/joint_states"] == 0
        client.leave.set()
        client.join(5)
        h.spin_until(lambda: not scene_channel.has_sinks(), max_spins=300)
        sent = view.forwarded[scene_topic]
        for _ in range(50):
            rig.advance()
            h.drain(2)
        assert view.forwarded[scene_topic] == sent  # after the client left: nothing
    finally:
        client.leave.set()
        h.close()


def test_a_port_in_use_is_one_clear_error(ros_context: Any) -> None:
    first = LevelingViewNode(context=ros_context, parameter_overrides=params({"port": 0}))
    try:
        port = first.server.port
        with pytest.raises(ViewError, match=f"cannot listen on 127.0.0.1:{port}.*in use"):
            LevelingViewNode(context=ros_context, parameter_overrides=params({"port": port}))
        with pytest.raises(ViewError, match="port must be an integer"):
            LevelingViewNode(context=ros_context, parameter_overrides=params({"port": 70000}))
    finally:
        first.destroy_node()
