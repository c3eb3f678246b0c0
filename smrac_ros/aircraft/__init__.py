"""The paper's simulation example: the F/A-18-like aircraft and the 9-g, 180-deg turn."""
