import math

import pytest

from dsmc_codegen.design.config import design_from_mapping
from dsmc_codegen.design.discretise import discretise, law_coefficients, qsd_width
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.design.model import PAPER_PLANT, Design, Gains, Limits, Plant, Scaling


def test_model_forms_agree():
    direct = Plant(126.8, 5.943e6, 1.141e8)
    m = 2.5e-3
    p = Plant.from_mbkd(m, 126.8 * m, 5.943e6 * m, 1.141e8 * m)
    assert (p.b, p.k, p.d) == pytest.approx((126.8, 5.943e6, 1.141e8), rel=1e-15)
    t = Plant.from_tf([2.282e8], [2.0, 253.6, 1.1886e7])
    assert (t.b, t.k, t.d) == pytest.approx((126.8, 5.943e6, 1.141e8), rel=1e-15)
    assert Plant.from_tf([0, 0, 1.141e8], [1, 126.8, 5.943e6]) == direct


def test_python_control_transfer_function():
    control = pytest.importorskip("control")
    p = Plant.from_control(control.tf([1.141e8], [1, 126.8, 5.943e6]))
    assert p == PAPER_PLANT


@pytest.mark.parametrize("num, den, match", [
    ([1.0, 2.0], [1, 126.8, 5.943e6], "numerator must be a constant"),
    ([1.0], [1, 126.8], "second order"),
    ([1.0], [1, 2, 3, 4], "second order"),
    ([0.0], [1, 2, 3], "all coefficients are zero"),
    ([1.0], [0, 0, 0], "all coefficients are zero"),
    ([float("nan")], [1, 2, 3], "not finite"),
])
def test_transfer_function_of_the_wrong_form_is_refused(num, den, match):
    with pytest.raises(DsmcError, match=match):
        Plant.from_tf(num, den)


@pytest.mark.parametrize("make, match", [
    (lambda: Plant(1, 1, 0), r"plant.d: .*got 0"),
    (lambda: Plant(float("inf"), 1, 1), r"plant.b: not finite"),
    (lambda: Gains(-1, 1, 1, 1), r"gains.lambda_p: must not be negative; got -1"),
    (lambda: Gains(1, 1, -5, 1), r"gains.lambda_s: must not be negative"),
    (lambda: Gains(1, 1, 1, 0), r"gains.phi: must be positive; got 0"),
    (lambda: Gains(0, 0, 1, 1), r"lambda_p \+ lambda_i must be positive"),
    (lambda: Limits(1, 1), r"limits.u_min: must be below limits.u_max"),
    (lambda: Scaling(0, 10), r"scaling.x_fullscale: must be positive"),
    (lambda: Design(T=0), r"sampling.T: must be positive; got 0 s"),
    (lambda: Design(T=float("nan")), r"sampling.T: not finite"),
])
def test_bad_values_name_parameter_value_and_range(make, match):
    with pytest.raises(DsmcError, match=match):
        make()


def test_paper_discretisation_numbers():
    dm = discretise(Design())
    assert dm.mbar == pytest.approx(62_500, rel=1e-12)
    assert dm.bbar == pytest.approx(-156_700, rel=1e-12)
    assert dm.kbar == pytest.approx(6_037_200, rel=1e-12)
    assert dm.dbar == 1.141e8
    # the identity the regrouped law relies on
    assert dm.mbar + (dm.bbar - dm.mbar) + (dm.kbar - dm.bbar) == pytest.approx(dm.kbar, rel=1e-15)
    c = law_coefficients(Design())
    assert c.c_d == pytest.approx(0.0529, rel=2e-3)
    assert c.c_b == pytest.approx(-1.37e-3, rel=3e-3)
    assert c.c_m == pytest.approx(5.48e-4, rel=1e-3)
    assert c.c_s == pytest.approx(8.8e-5, rel=5e-3)
    assert c.c_d - c.c_e == pytest.approx(c.c_i, rel=1e-12)


def test_qsd_width_eq26():
    d = Design(delta_p=1e5)
    dm = discretise(d)
    assert qsd_width(d, dm, 0.0) == pytest.approx(31 * 1e4 / dm.kbar)
    assert qsd_width(d, dm) == pytest.approx(31 * 1e4 / dm.kbar + 31 / dm.kbar * 1e5)


def test_mapping_round_trip_and_unknown_keys():
    from dsmc_codegen.design.config import design_to_mapping

    d = Design(delta_p=3.0)
    assert design_from_mapping(design_to_mapping(d)) == d
    with pytest.raises(DsmcError, match=r"unknown key 'lamda_p' in \[gains\].*did you mean 'lambda_p'"):
        design_from_mapping({"gains": {"lamda_p": 1}})
    with pytest.raises(DsmcError, match=r"more than one model form"):
        design_from_mapping({"plant": {"b": 1, "k": 2, "d": 3, "M": 1}})
    assert math.isclose(design_from_mapping({"plant": {"M": 2, "B": 2, "K": 4, "D": 6}}).plant.d, 3.0)
