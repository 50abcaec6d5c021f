"""The live view: the walking HEHA in the browser (viser)."""
