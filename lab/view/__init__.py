"""Measuring and picturing `deixis view`: a Foxglove WebSocket client, the bench, the screenshot."""
