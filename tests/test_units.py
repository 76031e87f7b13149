"""The unit registry and the boundary checks."""
import numpy as np
import pytest

from labkit.units import Quantity as Q
from labkit.units import UnitsError, check_units, parse_unit


@pytest.mark.parametrize(
    "a, b",
    [
        (Q(1.0, "psi"), Q(6894.757293168361, "Pa")),  # 1 lbf/in^2 exactly by definition
        (Q(1.0, "bar"), Q(14.503773773, "psi")),
        (Q(1.0, "darcy"), Q(9.869233e-13, "m**2")),  # 1 D = 0.9869233 um^2
        (Q(1.0, "mD*ft"), Q(3.00814e-16, "m**3")),
        (Q(2.0, "lb/ft**2"), Q(9.7649, "kg/m**2")),  # API RP 19D 2 lb/ft^2 = 9.76 kg/m^2 (thesis)
        (Q(250.0, "degF"), Q(121.111, "degC")),
        (Q(1.0, "ml/min"), Q(1.0 / 60e6, "m**3/s")),
    ],
)
def test_lab_unit_round_trips(a, b):
    assert a.to(b.units).magnitude == pytest.approx(b.magnitude, rel=1e-4)
    assert b.to(a.units).to(b.units).magnitude == pytest.approx(b.magnitude, rel=1e-12)


def test_table8_conductivity_by_hand():
    # thesis Table 8: 564.2 D x 4.700 mm = 8,699 mD ft (564200 mD x 0.0154199 ft = 8699.9)
    kw = (Q(564.2, "D") * Q(4.700, "mm")).to("mD*ft").magnitude
    assert kw == pytest.approx(8699.0, abs=1.0)


@pytest.mark.parametrize(
    "text, unit, absolute",
    [
        ("bar", "bar", None), ("psia", "psi", True), ("psig", "psi", False), ("bara", "bar", True),
        ("kPa(a)", "kPa", True), ("MPa abs", "MPa", True), ("°C", "degC", None), ("°F", "degF", None),
        ("cm²", "cm**2", None), ("ml/min", "ml/min", None), ("cm^3/min", "cm**3/min", None),
        ("mbar", "mbar", None), ("µm", "um", None), ("mD·ft", "mD*ft", None), ("D", "darcy", None),
        ("cm3/min", "cm**3/min", None), ("m2", "m**2", None), ("kg/m3", "kg/m**3", None),
    ],
)
def test_parse_unit(text, unit, absolute):
    got, abs_ = parse_unit(text)
    assert Q(1.0, got).to(unit).magnitude == pytest.approx(1.0, rel=1e-12)
    assert abs_ is absolute


def test_parse_unit_unknown():
    with pytest.raises(UnitsError, match="unknown unit 'blorps'"):
        parse_unit("blorps")


def test_check_units_decorator_messages():
    @check_units(length="[length]")
    def f(length):
        return length

    assert f(Q(1, "mm")) == Q(1, "mm")
    with pytest.raises(UnitsError, match=r"f\(\): argument 'length' must be a quantity with dimension \[length\]; got a plain float"):
        f(1.0)
    with pytest.raises(UnitsError, match=r"argument 'length' must have dimension \[length\]; got s"):
        f(Q(np.array([1.0]), "s"))


def test_plain_constants_agree_with_pint():
    from labkit import constants

    assert Q(1, "psi").to("Pa").magnitude == pytest.approx(constants.PSI, rel=1e-15)
    assert Q(1, "darcy").to("m**2").magnitude == pytest.approx(constants.DARCY, rel=1e-9)
    assert Q(1, "mD*ft").to("m**3").magnitude == pytest.approx(constants.MD_FT, rel=1e-9)
