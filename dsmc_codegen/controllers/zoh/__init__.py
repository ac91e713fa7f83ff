"""The ZOH-aware law (``law``): designed on the exact sampled plant, with its gain rule."""
