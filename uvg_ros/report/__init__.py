"""Figures in the style of the paper (matplotlib, Agg backend). May import the core."""
