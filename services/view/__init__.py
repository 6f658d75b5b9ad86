"""`deixis view`: a Foxglove WebSocket server fed from Zenoh (the cell in 3D, images, feedback)."""
