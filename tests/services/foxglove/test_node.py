"""The live Foxglove view: a real WebSocket client subscribes and receives the robot's states."""

import asyncio
import json
import struct

import websockets

from tests.helpers import client_session, loopback_system, wait_alive
from vaeloco.launcher import free_port
from vaeloco.shared.keys import Keys
from vaeloco.shared.log_schema import message_class_from_descriptors

SUBPROTOCOL = "foxglove.sdk.v1"  # the protocol Foxglove speaks to foxglove-sdk servers
MESSAGE_DATA = 0x01  # binary opcode: subscription id (u32), log time (u64), payload


async def receive_states(url: str, topics: set[str], wanted: int) -> dict:
    """Subscribe to ``topics`` once advertised; the messages received on each."""
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        advertised: dict[int, dict] = {}
        subscribed: dict[int, dict] = {}
        received: dict[str, list[bytes]] = {topic: [] for topic in topics}
        server_info = None
        while any(len(v) < wanted for v in received.values()):
            frame = await asyncio.wait_for(ws.recv(), timeout=30)
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "serverInfo":
                    server_info = op
                elif op["op"] == "advertise":
                    for channel in op["channels"]:
                        advertised[channel["id"]] = channel
                        if channel["topic"] in topics:
                            sub_id = len(subscribed) + 1
                            subscribed[sub_id] = channel
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                                {"id": sub_id, "channelId": channel["id"]}]}))
                continue
            assert frame[0] == MESSAGE_DATA
            sub_id, _log_time_ns = struct.unpack_from("<IQ", frame, 1)
            received[subscribed[sub_id]["topic"]].append(frame[13:])
        return {"server_info": server_info, "channels": subscribed, "received": received}


def test_a_websocket_client_receives_states_and_frames(tmp_path):
    keys = Keys("anymal_b")
    port = free_port()
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        procs.start("run", "foxglove", "--ws-port", str(port))
        wait_alive(session, keys.alive("foxglove"))
        procs.start("run", "sim", "--duration", "20")
        wait_alive(session, keys.alive("sim"))
        result = asyncio.run(receive_states(f"ws://127.0.0.1:{port}",
                                            {keys.state, "/tf", "/robot_description"}, 3))
        session.close()
    assert result["server_info"] is not None
    by_topic = {c["topic"]: c for c in result["channels"].values()}
    state_channel = by_topic[keys.state]
    assert state_channel["encoding"] == "protobuf"
    assert state_channel["schemaName"] == "vaeloco.RobotState"
    import base64

    cls = message_class_from_descriptors("vaeloco.RobotState",
                                         base64.b64decode(state_channel["schema"]))
    states = [cls.FromString(data) for data in result["received"][keys.state]]
    assert all(0.4 < s.base_pos_world[2] < 0.7 for s in states)  # the robot, standing
    ks = [s.k for s in states]
    assert ks == sorted(ks) and len(set(ks)) == len(ks)
    assert by_topic["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    urdf = json.loads(result["received"]["/robot_description"][0])["data"]
    assert "<robot" in urdf
