"""Perception: labelled video → per-frame, per-picker activity observations (the seed paper pipeline)."""
