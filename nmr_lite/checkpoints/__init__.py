"""Checkpoint files, nmr_lite's and the authors', and the shipped models."""
