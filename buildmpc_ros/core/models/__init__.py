"""Model identification: physics-informed ARMAX, random forest with linear leaves, ICNN."""
