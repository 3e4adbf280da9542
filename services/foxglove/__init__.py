"""The live view: the robot's Zenoh traffic and its 3D scene on Foxglove's WebSocket protocol."""
