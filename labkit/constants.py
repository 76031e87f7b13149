"""Unit factors as plain floats, for unit-free kernels and table conversions (no pint import).

Each is checked against pint in tests/test_units.py.
"""
PSI = 6894.757293168361  # Pa per psi (lbf/in^2, exact by definition)
DARCY = 9.869233e-13  # m^2 per darcy
MD_FT = 1e-3 * DARCY * 0.3048  # m^3 per mD ft (conductivity)
HOUR = 3600.0  # s
ZERO_CELSIUS = 273.15  # K
