"""The live view: a Foxglove WebSocket server (foxglove-sdk) bridging the running stack (``sslrl view``)."""
