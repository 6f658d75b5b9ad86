"""MCAP files in deixis's layout (topic = key, encoding msgpack, JSON Schema): pure read and write, no Zenoh."""
