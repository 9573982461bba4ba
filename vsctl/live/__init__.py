"""Live view of a trial in Foxglove: the WebSocket server and the layout (docs/live.md)."""
