"""benchmarks/toolkit/timing.py: the one timing helper's call counts, clock arithmetic and statistics."""

import itertools

import pytest
from toolkit.timing import Timing, measure, per_call_us, timer


def scripted_clock(*seconds):
    """A clock that returns the given readings in turn."""
    readings = iter(seconds)
    return lambda: next(readings)


def test_measure_calls_warmup_plus_repeats_times_and_times_only_the_repeats():
    """fn runs warmup + repeats times; the timing holds one sample per repeat."""
    calls = itertools.count()
    timing = measure(lambda: next(calls), "cpu", warmup=3, repeats=5)
    assert next(calls) == 8
    assert len(timing.samples_ms) == 5


def test_median_and_spread_of_a_scripted_clock():
    """Durations 1, 4, 2 s (scripted readings) give median 2000 ms, min 1000, max 4000."""
    clock = scripted_clock(0.0, 1.0, 10.0, 14.0, 20.0, 22.0)
    timing = measure(lambda: None, "cpu", warmup=2, repeats=3, clock=clock)
    assert timing.samples_ms == pytest.approx((1000.0, 4000.0, 2000.0))
    assert (timing.median_ms, timing.min_ms, timing.max_ms) == pytest.approx((2000.0, 1000.0, 4000.0))


def test_quartiles_and_row_keys():
    """Quartiles of 1..5 ms are 2 and 4; row() names its keys with the prefix and the _ms unit."""
    timing = Timing((5.0, 1.0, 3.0, 2.0, 4.0))
    assert timing.quartiles_ms == pytest.approx((2.0, 4.0))
    assert timing.row("forward_") == {"forward_median_ms": 3.0, "forward_min_ms": 1.0, "forward_max_ms": 5.0,
                                      "forward_repeats": 5}


def test_timer_on_the_cpu_reads_the_clock_around_one_call():
    """One call between readings 2.0 and 2.5 s is 500 ms."""
    assert timer("cpu", clock=scripted_clock(2.0, 2.5))(lambda: None) == pytest.approx(500.0)


def test_per_call_us_divides_the_loop_by_its_iterations():
    """10 calls in 0.02 s of scripted clock are 2000 us each, after warm-up calls that are not timed."""
    calls = itertools.count()
    assert per_call_us(lambda: next(calls), "cpu", warmup=4, iterations=10,
                       clock=scripted_clock(1.0, 1.02)) == pytest.approx(2000.0)
    assert next(calls) == 14


def test_measure_refuses_no_repeats():
    """Zero timed calls have no median: refused, naming the argument."""
    with pytest.raises(ValueError, match="repeats"):
        measure(lambda: None, "cpu", repeats=0)
