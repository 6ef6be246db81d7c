"""Every numeric command-line option at its boundaries, generated from the parser itself.

The ranges below are the specification, written independently of the code: an option the
parser has and this table lacks fails the test (a new option cannot be forgotten), as does
a range in the code that differs from the table. Each option is then parsed at 0, 1, its
lowest and largest allowed values and one step past each (and NaN/inf for floats), and must
be accepted exactly when the table's range holds the value.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from h4d.cli.checks import Ranged
from h4d.cli.main import build_parser

I31 = 2**31 - 1
# (command..., option): (kind, low, high, low_open); high None = unbounded (floats only)
EXPECTED = {
    **{
        (cmd, "--points-per-mesh"): (int, 1, 10_000_000, False)
        for cmd in ("reconstruct", "retarget", "fit", "complete", "predict")
    },
    **{(cmd, "--overlap"): (int, 0, 29, False) for cmd in ("reconstruct", "retarget", "fit", "complete", "predict")},
    **{
        (cmd, "--seed"): (int, 0, 2**32 - 1, False) for cmd in ("reconstruct", "retarget", "fit", "complete", "predict")
    },
    **{(cmd, "--iterations"): (int, 1, 1_000_000, False) for cmd in ("fit", "complete", "predict")},
    ("complete", "--frames"): (int, 1, 1_000_000, False),
    ("predict", "--future"): (int, 1, 100_000, False),
    ("view", "--fps"): (float, 0.0, 1000.0, True),
    ("view", "--window"): (int, 0, I31, False),
    ("export", "--fps"): (float, 0.0, 1000.0, True),
    ("body build", "--samples"): (int, 2, 100_000, False),
    ("body build", "--seed"): (int, 0, 2**32 - 1, False),
    ("body build", "--lite-vertices"): (int, 100, 1_000_000, False),
    ("body check", "--bodies"): (int, 1, 10_000, False),
    ("data build", "--fps"): (float, 0.0, 1000.0, True),
    ("data build", "--points"): (int, 1, 1_000_000, False),
    ("data build", "--threads"): (int, 1, 1024, False),
    ("data show", "--window"): (int, 0, I31, False),
    ("data show", "--frames"): (int, 1, 30, False),
    ("data show", "--yaw"): (float, -360.0, 360.0, False),
    ("data captures", "--windows"): (int, 1, I31, False),
    ("data captures", "--views"): (int, 1, 8, False),
    ("data captures", "--scale"): (float, 0.05, 2.0, False),
    ("data captures", "--seed"): (int, 0, 2**32 - 1, False),
    ("data download cmu", "--timeout"): (float, 0.0, 3600.0, True),
    ("motion import", "--fps"): (float, 0.0, 1000.0, True),
    ("motion import", "--source-fps"): (float, 0.0, 10_000.0, True),
    ("motion import", "--reference-frame"): (int, 0, I31, False),
    ("motion compare", "--fps"): (float, 0.0, 1000.0, True),
    ("motion compare", "--offset"): (int, 0, I31, False),
    ("motion show", "--frames"): (int, 1, 1000, False),
    ("motion check", "--fps"): (float, 0.0, 1000.0, True),
    ("lmm fit", "--variance"): (float, 0.0, 1.0, True),
    ("landmarks cache", "--frames"): (int, 1, 100_000_000, False),
    ("landmarks cache", "--points"): (int, 1, 1_000_000, False),
    ("landmarks cache", "--frames-per-window"): (int, 1, 30, False),
    ("landmarks cache", "--seed"): (int, 0, 2**32 - 1, False),
    ("landmarks train", "--steps"): (int, 1, I31, False),
    ("landmarks train", "--minutes"): (float, 0.0, None, True),
    ("landmarks train", "--batch"): (int, 1, 65_536, False),
    ("landmarks train", "--lr"): (float, 0.0, 10.0, True),
    ("landmarks train", "--threads"): (int, 1, 1024, False),
    ("landmarks train", "--global-width"): (int, 1, 65_536, False),
    ("landmarks train", "--mirror"): (float, 0.0, 1.0, False),
    ("landmarks train", "--view"): (float, 0.0, 1.0, False),
    ("landmarks cache", "--recombine"): (float, 0.0, 1.0, False),
    ("landmarks train", "--tilt"): (float, 0.0, 90.0, False),
    ("landmarks eval", "--windows"): (int, 1, I31, False),
    ("landmarks eval", "--points"): (int, 1, 1_000_000, False),
    ("train", "--stage"): (int, 0, 2, False),
    ("train", "--steps"): (int, 0, I31, False),
    ("train", "--minutes"): (float, 0.0, None, True),
    ("eval", "--windows"): (int, 1, I31, False),
    ("eval", "--decode-stages"): (int, 1, 2, False),
    ("eval", "--points"): (int, 1, 1_000_000, False),
    ("eval", "--offset-frames"): (int, 0, 30, False),
}


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, path + (name,))
    if path:
        yield " ".join(path), parser


def _numeric_options(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if action.option_strings and (action.type in (int, float) or isinstance(action.type, Ranged)):
            yield action


def _minimal_argv(command: str, parser: argparse.ArgumentParser, skip: argparse.Action) -> list[str]:
    """The command with every required argument filled, so that one option can be probed."""
    argv = command.split()
    for action in parser._actions:
        if action is skip or isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        value = str(action.choices[0]) if action.choices else "x"
        if not action.option_strings:  # a positional
            argv += [value] if action.nargs in (None, "+", 1) else []
        elif action.required:
            argv += [action.option_strings[0], value]
    return argv


def _probes(kind, low, high):
    if kind is int:
        values = {0, 1, low - 1, low, low + 1}
        values |= {high, high + 1} if high is not None else set()
        return sorted(values)
    values = [
        0.0,
        1.0,
        low,
        float(np.nextafter(low, -np.inf)),
        float(np.nextafter(low, np.inf)),
        math.nan,
        math.inf,
        -math.inf,
    ]
    if high is not None:
        values += [high, float(np.nextafter(high, np.inf)), float(np.nextafter(high, -np.inf))]
    return values


def _in_range(value, low, high, low_open) -> bool:
    if not math.isfinite(value):
        return False
    return (value > low if low_open else value >= low) and (high is None or value <= high)


PARSER = build_parser()
OPTIONS = [
    (
        command,
        action.option_strings[-1] if action.option_strings[-1].startswith("--") else action.option_strings[0],
        parser,
        action,
    )
    for command, parser in _commands(PARSER)
    for action in _numeric_options(parser)
]


def test_every_numeric_option_has_a_declared_range():
    found = {(command, name) for command, name, _, _ in OPTIONS}
    assert found - EXPECTED.keys() == set(), "options missing from EXPECTED (state their range there)"
    assert EXPECTED.keys() - found == set(), "EXPECTED names options the parser no longer has"
    for command, name, _, action in OPTIONS:
        kind, low, high, low_open = EXPECTED[(command, name)]
        if action.choices is not None:  # a fixed set of integers
            assert action.type is int and sorted(action.choices) == list(range(low, high + 1)), (command, name)
            continue
        rng = action.type
        assert isinstance(rng, Ranged), f"{command} {name}: declare it with a Ranged type (h4d.cli.checks)"
        assert (rng.kind, rng.low, rng.high, rng.low_open) == (kind, low, high, low_open), (command, name, rng)


@pytest.mark.parametrize("command,name,parser,action", OPTIONS, ids=[f"{c}:{n}" for c, n, _, _ in OPTIONS])
def test_option_boundaries(command, name, parser, action, capsys):
    kind, low, high, low_open = EXPECTED[(command, name)]
    argv = _minimal_argv(command, parser, action)
    for value in _probes(kind, low, high):
        text = repr(value) if kind is float else str(value)
        accepted = _in_range(value, low, high, low_open)
        if accepted:
            args = PARSER.parse_args(argv + [name, text])
            parsed = getattr(args, action.dest)
            parsed = parsed[0] if isinstance(parsed, list) else parsed
            assert parsed == value and type(parsed) is kind, (command, name, text, parsed)
        else:
            with pytest.raises(SystemExit) as exit_:
                PARSER.parse_args(argv + [name, text])
            assert exit_.value.code == 2, (command, name, text)
            err = capsys.readouterr().err
            assert name in err, (command, name, text, err)  # the message names the option


def test_non_numbers_are_refused_with_the_option_named(capsys):
    with pytest.raises(SystemExit):
        PARSER.parse_args(["predict", "x", "-o", "y", "--future", "ten"])
    err = capsys.readouterr().err
    assert "--future" in err and "expected an integer" in err


def test_ranged_type_rejects_what_it_should():
    fps = Ranged(float, 0.0, 1000.0, low_open=True)
    assert fps("30") == 30.0 and fps("1000") == 1000.0
    for bad in ("0", "-1", "1000.5", "nan", "inf", "1e400"):
        with pytest.raises(argparse.ArgumentTypeError, match=r"\(0, 1000\]"):
            fps(bad)
    with pytest.raises(TypeError):
        Ranged(int, 0, None)  # an integer option names its largest value


def test_every_output_option_refuses_an_empty_name(capsys):
    from h4d.cli.checks import output_path

    outputs = [
        (command, parser, action)
        for command, parser in _commands(PARSER)
        for action in parser._actions
        if set(action.option_strings) & {"-o", "--out", "--output"}
    ]
    assert len(outputs) >= 15
    for command, parser, action in outputs:
        assert action.type is output_path, f"{command} {action.option_strings}: declare it type=output_path"
        with pytest.raises(SystemExit) as exit_:
            PARSER.parse_args(_minimal_argv(command, parser, action) + [action.option_strings[-1], ""])
        assert exit_.value.code == 2 and "an empty path" in capsys.readouterr().err, command
