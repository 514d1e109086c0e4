"""The deck-motion model against closed forms (MODEL.md section 5)."""

import math

import numpy as np
import pytest

from deck_motion import (
    CONDITIONS,
    DECK_SIGNAL_NAMES,
    HEADINGS,
    TABLE1,
    DeckMotion,
    DeckMotionError,
)

EPS = np.finfo(float).eps


def test_signal_names_order():
    pose = ["x", "y", "z", "psi", "theta", "phi"]
    expected = [f"deck.{n}" for n in pose] + [f"deck.{n}_dot" for n in pose] + [f"deck.{n}_ddot" for n in pose]
    assert list(DECK_SIGNAL_NAMES) == expected
    assert CONDITIONS == ("operational", "survival")
    assert HEADINGS == (0, 45, 90)


def test_table1_values():
    # Table 1 of the paper, transcribed in MODEL.md section 5.
    assert TABLE1[("operational", 0)] == (0.1343, 0.0023, 0.0)
    assert TABLE1[("operational", 45)] == (0.1115, 0.0008, 0.0023)
    assert TABLE1[("operational", 90)] == (0.1140, 0.0, 0.0045)
    assert TABLE1[("survival", 0)] == (0.4458, 0.0061, 0.0)
    assert TABLE1[("survival", 45)] == (0.3521, 0.0023, 0.0077)
    assert TABLE1[("survival", 90)] == (0.3724, 0.0, 0.0138)
    assert len(TABLE1) == 6


def test_from_table_and_switches():
    m = DeckMotion.from_table("survival", 45)
    assert (m.a3, m.a5, m.a6) == TABLE1[("survival", 45)]
    assert DeckMotion.from_table(1, 45.0) == m  # int condition, float heading
    assert DeckMotion.from_table(0, 90) == DeckMotion.from_table("operational", 90)
    heave_only = DeckMotion.from_table("operational", 0, pitch=False, roll=False)
    assert (heave_only.a3, heave_only.a5, heave_only.a6) == (0.1343, 0.0, 0.0)
    no_heave = DeckMotion.from_table("operational", 45, heave=False)
    assert (no_heave.a3, no_heave.a5, no_heave.a6) == (0.0, 0.0008, 0.0023)
    opts = DeckMotion.from_table("operational", 0, period=8.0, z0=30.0, ramp_time=0.0)
    assert (opts.period, opts.z0, opts.ramp_time) == (8.0, 30.0, 0.0)


def test_unknown_keyword_is_an_error():
    with pytest.raises(TypeError):
        DeckMotion.from_table("operational", 0, heading_deg=45)
    with pytest.raises(TypeError):
        DeckMotion(0.1, 0.0, 0.0, 10.0)  # options are keyword-only


def test_frozen():
    m = DeckMotion(0.1, 0.0, 0.0)
    with pytest.raises(AttributeError):
        m.a3 = 0.2


@pytest.mark.parametrize("ramp_time", [10.0, 7.3, 0.0])
@pytest.mark.parametrize("key", sorted(TABLE1))
def test_derivatives_match_central_differences(key, ramp_time):
    m = DeckMotion.from_table(*key, ramp_time=ramp_time)
    h = 1e-4
    t = np.linspace(0.05, 25.0, 997)
    # keep the stencil off the kinks of the ramp at t = 0 and t = ramp_time
    t = t[(np.abs(t - ramp_time) > 2 * h)]
    sp, s0, sm = m.signals(t + h), m.signals(t), m.signals(t - h)
    fd1 = (sp[:, :6] - sm[:, :6]) / (2 * h)
    fd2 = (sp[:, 6:12] - sm[:, 6:12]) / (2 * h)
    # Central-difference truncation error is h^2/6 |f'''|.  For f = a r(t) sin(w t)
    # with |r^(j)| <= k^j (k = pi/Tr) and |sin^(j)| <= w^j, Leibniz gives
    # |f^(n)| <= a (w + k)^n.  Rounding adds about 2 eps |f| / (2h) per difference.
    w = 2 * math.pi / m.period
    k = math.pi / ramp_time if ramp_time > 0 else 0.0
    amp = np.array([0, 0, m.a3, 0, m.a5, m.a6])
    scale = np.array([0, 0, m.z0 + m.a3, 0, m.a5, m.a6])
    tol1 = h**2 / 6 * amp * (w + k) ** 3 + 4 * EPS * scale / h + 1e-300
    tol2 = h**2 / 6 * amp * (w + k) ** 4 + 4 * EPS * amp * (w + k) / h + 1e-300
    assert np.all(np.abs(fd1 - s0[:, 6:12]) <= tol1)
    assert np.all(np.abs(fd2 - s0[:, 12:18]) <= tol2)


def test_scalar_and_array_shapes():
    m = DeckMotion.from_table("operational", 45)
    assert m.signals(3.0).shape == (18,)
    assert m.signals(np.float64(3.0)).shape == (18,)
    arr = m.signals(np.array([0.0, 1.0, 2.5]))
    assert arr.shape == (3, 18)
    np.testing.assert_array_equal(arr[1], m.signals(1.0))
    # x, y, psi and their derivatives stay zero
    assert np.all(arr[:, [0, 1, 3, 6, 7, 9, 12, 13, 15]] == 0.0)


def test_paper_motion_without_ramp():
    m = DeckMotion.from_table("survival", 0, ramp_time=0.0)
    t = np.linspace(0.0, 20.0, 101)
    s = m.signals(t)
    w = 2 * math.pi / 10.0
    # exact closed forms of the paper's harmonic motion (same formula: rounding only)
    np.testing.assert_allclose(s[:, 2], 36.0 + 0.4458 * np.sin(w * t), rtol=0, atol=1e-14 * 36)
    np.testing.assert_allclose(s[:, 4], 0.0061 * np.sin(w * t), rtol=0, atol=1e-18)
    np.testing.assert_allclose(s[:, 8], 0.4458 * w * np.cos(w * t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(s[:, 14], -0.4458 * w**2 * np.sin(w * t), rtol=0, atol=1e-15)
    # starts moving at once: velocity at t = 0 is a3 w
    assert s[0, 8] == pytest.approx(0.4458 * w, rel=1e-15)


def test_ramp_start_is_at_rest():
    m = DeckMotion.from_table("survival", 45)
    s = m.signals(np.array([-1.0, 0.0]))
    np.testing.assert_array_equal(s[:, :12], np.tile(m.signals(-5.0)[:12], (2, 1)))
    assert s[0, 2] == 36.0 and s[0, 8] == 0.0


@pytest.mark.parametrize("ramp_time", [10.0, 7.3])
def test_continuity_at_ramp_end(ramp_time):
    m = DeckMotion.from_table("survival", 45, ramp_time=ramp_time)
    d = 1e-9
    before, at, after = m.signals(ramp_time - d), m.signals(ramp_time), m.signals(ramp_time + d)
    w = 2 * math.pi / m.period
    # position and velocity are continuous: a jump larger than a step of d times
    # the largest rate (a (w + k)^n, see above) would be a discontinuity
    k = math.pi / ramp_time
    amp = max(m.a3, m.a5, m.a6)
    for block, n in ((slice(0, 6), 1), (slice(6, 12), 2)):
        assert np.all(np.abs(before[block] - after[block]) <= 2 * d * amp * (w + k) ** n + 1e-13)
        assert np.all(np.abs(at[block] - after[block]) <= d * amp * (w + k) ** n + 1e-13)
    # the acceleration jumps by r''(Tr-) a sin(w Tr), r''(Tr-) = -(k^2)/2
    jump = after[12:] - before[12:]
    s = math.sin(w * ramp_time)
    expected = np.zeros(6)
    expected[[2, 4, 5]] = 0.5 * k**2 * np.array([m.a3, m.a5, m.a6]) * s
    np.testing.assert_allclose(jump, expected, rtol=0, atol=3 * d * amp * (w + k) ** 3 + 1e-12)


def test_default_ramp_has_continuous_acceleration():
    # with Tr = T the jump r''(Tr-) a sin(2 pi) vanishes
    m = DeckMotion.from_table("survival", 45)
    d = 1e-9
    jump = m.signals(10.0 + d)[12:] - m.signals(10.0 - d)[12:]
    assert np.all(np.abs(jump) < 1e-8)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(period=0.0), ["period", "0.0", "> 0"]),
        (dict(period=-2.0), ["period", "-2.0", "> 0"]),
        (dict(period=math.inf), ["period", "inf", "finite"]),
        (dict(ramp_time=-1.0), ["ramp_time", "-1.0", ">= 0"]),
        (dict(z0=math.nan), ["z0", "nan", "finite"]),
    ],
)
def test_bad_options_name_parameter_value_and_range(kwargs, words):
    with pytest.raises(DeckMotionError) as e:
        DeckMotion(0.1, 0.0, 0.0, **kwargs)
    for w in words:
        assert w in str(e.value)


def test_bad_amplitude():
    with pytest.raises(DeckMotionError, match=r"a5 \(pitch amplitude\) = nan .*finite"):
        DeckMotion(0.1, math.nan, 0.0)


def test_unknown_condition_lists_allowed():
    with pytest.raises(DeckMotionError) as e:
        DeckMotion.from_table("storm", 0)
    msg = str(e.value)
    assert "'storm'" in msg and "operational" in msg and "survival" in msg and "0 or" in msg
    with pytest.raises(DeckMotionError, match="condition = 2"):
        DeckMotion.from_table(2, 0)
    with pytest.raises(DeckMotionError, match="condition = True"):
        DeckMotion.from_table(True, 0)


def test_unknown_heading_lists_allowed():
    with pytest.raises(DeckMotionError) as e:
        DeckMotion.from_table("operational", 30)
    msg = str(e.value)
    assert "heading = 30" in msg and "0, 45, 90" in msg
    assert isinstance(e.value, ValueError)


@pytest.mark.parametrize("ramp", [0.0, 10.0])
def test_scalar_path_equals_vector_path(ramp):
    """signals(float) takes a scalar fast path (the deck FMU calls it every
    step); it must give the vector path's values. Both evaluate the same
    expressions in the same order; the only possible difference is the last
    bit of sin/cos between math and numpy on some CPUs, hence 1 ulp-scale
    tolerance (4e-16 relative on z0 = 36 m), and exact equality here where
    they agree."""
    m = DeckMotion.from_table("survival", 45, ramp_time=ramp)
    t = np.concatenate([np.linspace(-1.0, 25.0, 2601), [0.0, ramp, 10.0]])
    vec = m.signals(t)
    sca = np.array([m.signals(float(x)) for x in t])
    np.testing.assert_allclose(sca, vec, rtol=4e-16, atol=1e-18)
