"""The simulated world: tracks, the batched simulator and its sharded form, the Gymnasium envs, and
the renderer that draws camera frames of a track."""
