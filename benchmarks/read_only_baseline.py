"""Baseline for the `labkit process` benchmark: import the same stack and only read the file.

Imports pandas, xarray, pint (with a unit registry) and netCDF4, then reads the
log with pandas.read_csv and nothing else.
"""
import sys

import netCDF4  # noqa: F401
import pandas as pd
import pint
import xarray  # noqa: F401

ureg = pint.UnitRegistry()
frame = pd.read_csv(sys.argv[1], sep="\t", comment="#", encoding="utf-8")
print(len(frame), "rows,", len(frame.columns), "columns")
