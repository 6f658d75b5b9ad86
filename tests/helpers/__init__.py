"""What tests share: paths, an isolated Zenoh network, deixis as a process, stand-in publishers,
tiny pose graphs and hand-labelled photos. Tests import from here, never from one another or
from conftest (which keeps only fixtures and hooks)."""
