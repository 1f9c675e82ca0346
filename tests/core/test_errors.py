"""The user error types and how a command line reports them: a ``SurgforceError`` (or an OmegaConf
config error) prints its message and exits 1 without a traceback; any other exception is a bug and
propagates with its traceback; each type is also the built-in it refines."""

from __future__ import annotations

import logging

import pytest
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError

from core.errors import (
    ConfigError,
    DataValidationError,
    MissingFileError,
    MissingModuleError,
    MissingRunError,
    SurgforceError,
    UnknownNameError,
    user_errors_without_traceback,
)
from core.registry import Registry

LOG = logging.getLogger("test")


@pytest.mark.parametrize("exc", [ConfigError("protocol.n_split: no such setting"), UnknownNameError("unknown network 'x'; valid: a, b"),
                                 MissingFileError("store data/x.h5 does not exist"), MissingModuleError("family 'x' has no exporter"),
                                 MissingRunError("no completed experiment runs"), DataValidationError("f.csv", "not a number", "r1", "force")])
def test_a_user_error_is_its_message_and_status_1(exc, caplog, monkeypatch):
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    with pytest.raises(SystemExit) as stop, caplog.at_level(logging.ERROR):
        with user_errors_without_traceback(LOG, "job"):
            raise exc
    assert stop.value.code == 1
    (record,) = caplog.records
    assert record.exc_info is None and str(exc) in record.getMessage() and type(exc).__name__ in record.getMessage()


def test_an_omegaconf_config_error_is_a_user_error_too(caplog):
    with pytest.raises(SystemExit), caplog.at_level(logging.ERROR):
        with user_errors_without_traceback(LOG, "job"):
            OmegaConf.create({"a": 1}, flags={"struct": True}).b   # noqa: B018
    assert "ConfigAttributeError" in caplog.records[0].getMessage()


@pytest.mark.parametrize("bug", [ValueError("operands could not be broadcast"), KeyError("column"), FileNotFoundError("x"), ZeroDivisionError()])
def test_any_other_exception_keeps_its_traceback(bug):
    with pytest.raises(type(bug)):
        with user_errors_without_traceback(LOG, "job"):
            raise bug


def test_hydra_full_error_shows_the_traceback_of_a_user_error(monkeypatch, caplog):
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    with pytest.raises(ConfigError), caplog.at_level(logging.ERROR):
        with user_errors_without_traceback(LOG, "job"):
            raise ConfigError("bad")
    assert caplog.records[0].exc_info is not None


def test_each_type_is_the_builtin_it_refines():
    assert issubclass(ConfigError, ValueError) and issubclass(DataValidationError, ValueError)
    assert issubclass(UnknownNameError, KeyError) and issubclass(MissingFileError, FileNotFoundError)
    assert issubclass(MissingModuleError, ModuleNotFoundError) and issubclass(MissingRunError, RuntimeError)
    assert all(issubclass(t, SurgforceError) for t in (ConfigError, UnknownNameError, MissingFileError, MissingModuleError, DataValidationError))
    assert not issubclass(ConfigKeyError, SurgforceError)
    # an unknown name reads as a sentence, not as KeyError's quoted repr
    assert str(UnknownNameError("unknown network 'x'")) == "unknown network 'x'"


def test_the_registry_refuses_an_unknown_name_listing_the_valid_ones():
    reg: Registry = Registry("widget")
    reg.register("b")(lambda: 2)
    reg.register("a")(lambda: 1)
    assert reg.build("a") == 1 and reg.names() == ["a", "b"]
    with pytest.raises(UnknownNameError, match="unknown widget 'c'; valid: a, b"):
        reg.get("c")
    with pytest.raises(KeyError, match="registered twice"):
        reg.register("a")(lambda: 3)
