"""Live view of a trial in Foxglove: the WebSocket server (:mod:`vsctl.live.server`) and the
layout that shows the paper's figures (:mod:`vsctl.live.layout`)."""
