"""The live graph in Foxglove: a WebSocket bridge node (``fc_foxglove.node``)."""
