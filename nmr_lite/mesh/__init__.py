"""Meshes as arrays and files: checks, queries and the unit cube; reading and writing."""
