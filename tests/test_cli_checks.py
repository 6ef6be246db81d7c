"""h4d.cli.checks on its own: the ranges, their descriptions and the messages argparse prints
(tests/test_cli_boundaries.py probes every option of the real parser with them)."""

from __future__ import annotations

import argparse

import pytest

from h4d.cli.checks import MAX_INDEX, Ranged, between, count, output_path, positive


def test_the_factories_build_the_ranges_they_name():
    assert count() == Ranged(int, 1, MAX_INDEX)
    assert count(0, 29) == Ranged(int, 0, 29)
    assert positive() == Ranged(float, 0.0, None, low_open=True)
    assert positive(1000.0) == Ranged(float, 0.0, 1000.0, low_open=True)
    assert between(-1.5, 2.0) == Ranged(float, -1.5, 2.0)


@pytest.mark.parametrize(
    "ranged, text",
    [
        (count(0, 29), "[0, 29]"),
        (count(), f"[1, {MAX_INDEX}]"),
        (positive(), "(0, inf)"),
        (positive(1000.0), "(0, 1000]"),
        (between(0.25, 3.0), "[0.25, 3]"),
    ],
)
def test_each_range_describes_itself(ranged, text):
    assert ranged.describe() == text


def test_values_in_and_out_and_the_messages():
    assert count(0, 29)("0") == 0 and count(0, 29)("29") == 29 and isinstance(count()("7"), int)
    with pytest.raises(argparse.ArgumentTypeError) as info:
        count(0, 29)("30")
    assert str(info.value) == "must be in [0, 29], got 30"
    with pytest.raises(argparse.ArgumentTypeError) as info:
        count()("2.5")
    assert str(info.value) == "expected an integer, got '2.5'"
    with pytest.raises(argparse.ArgumentTypeError) as info:
        positive()("many")
    assert str(info.value) == "expected a number, got 'many'"
    for bad in ("0", "-1", "nan", "inf"):
        with pytest.raises(argparse.ArgumentTypeError, match=r"^must be in \(0, inf\), got "):
            positive()(bad)
    assert positive()("1e-9") == 1e-9 and between(0.25, 3.0)("0.25") == 0.25


def test_a_range_that_cannot_be_tested_is_refused():
    with pytest.raises(TypeError, match="^Ranged is for int or float options$"):
        Ranged(str, 0, 1)
    with pytest.raises(TypeError, match=r"^an integer option names its closed range \[low, high\]$"):
        Ranged(int, 0, None)
    with pytest.raises(TypeError, match=r"^an integer option names its closed range \[low, high\]$"):
        Ranged(int, 0, 5, low_open=True)


def test_an_empty_output_path_is_refused():
    with pytest.raises(argparse.ArgumentTypeError) as info:
        output_path("")
    assert str(info.value) == "an empty path; name the file or folder to write"
