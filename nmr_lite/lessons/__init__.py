"""What the notebooks use and nothing else needs: figures, viewers and the exercises' checks."""
