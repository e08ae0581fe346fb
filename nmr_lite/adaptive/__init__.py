"""Adaptive refinement: conforming red-green refinement and where to refine."""
