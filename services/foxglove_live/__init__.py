"""The live Foxglove view: every running mission on Foxglove's WebSocket protocol (the
foxglove-sdk server), with the same channels as a recording. `flyalong up --foxglove`."""
