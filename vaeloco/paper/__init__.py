"""The paper's experiments reproduced from our own runs (``vaeloco paper <name>``); each writes
its figure(s) and a JSON of numbers, and REPRODUCTION.md sets them beside the paper's."""
