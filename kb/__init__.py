"""Knowledge base of seated postures over stature and mass."""
