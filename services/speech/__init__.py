"""What the operator says, as every service that listens reads it: words and the transcript gate.

Pure (no I/O); it imports only `schemas`."""
