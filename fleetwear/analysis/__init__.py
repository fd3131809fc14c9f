"""Single-wheel studies: stability, Hopf points, one window, polygon growth over mileage, the paper's figures."""
