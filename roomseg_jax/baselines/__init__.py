"""Offline room segmenters (morphological, distance, Voronoi) and exploration baselines (WFD, FFD)."""
