"""Errors compose their own message; naming a file makes a new error, never edits one."""

import pytest

from mapcli.errors import FitError, SensorFaultError, TruncatedLogError, UnsafeModelFile


def test_naming_a_file_gives_a_new_error_of_the_same_kind():
    error = FitError("constant wrench", hint="check the sensor")
    named = error.naming("run.mcap")
    assert type(named) is FitError and named is not error
    assert str(named) == "run.mcap: constant wrench; check the sensor"
    assert error.path is None and str(error) == "constant wrench; check the sensor"


def test_an_error_that_names_a_file_keeps_it():
    error = FitError("constant wrench", path="a.mcap")
    assert error.naming("b.mcap") is error


def test_subclasses_keep_their_own_arguments_when_named():
    fault = SensorFaultError(("tz",), ("0.0",)).naming("run.mcap")
    assert isinstance(fault, SensorFaultError) and fault.axes == ("tz",)
    assert str(fault).startswith("run.mcap: wrench axis tz is constant (0.0)")
    cut = TruncatedLogError("damaged log", readable=7).naming("run.mcap")
    assert isinstance(cut, TruncatedLogError) and cut.readable == 7
    unsafe = UnsafeModelFile("m/classifier.joblib", "it names posix.system")
    assert unsafe.naming("run.mcap") is unsafe  # its message names its own file


def test_the_naming_block_names_the_file_of_an_error_raised_without_one():
    from mapcli.errors import naming

    with pytest.raises(FitError, match=r"^run\.mcap: constant wrench$"), naming("run.mcap"):
        raise FitError("constant wrench")
    with pytest.raises(FitError, match=r"^a\.mcap: constant wrench$"), naming("run.mcap"):
        raise FitError("constant wrench", path="a.mcap")
