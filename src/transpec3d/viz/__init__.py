"""Colour maps, figures and the HTML report."""
