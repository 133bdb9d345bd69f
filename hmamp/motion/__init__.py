"""Reference motion: clips of human tool use, the AMP feature function, the motion dataset."""
