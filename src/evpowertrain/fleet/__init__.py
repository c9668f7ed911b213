"""Real vehicles: readers of published test data and the vehicles built from them."""
