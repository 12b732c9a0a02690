"""The viser web viewer of seated postures."""
