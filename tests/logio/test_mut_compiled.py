"""When the reader takes its compiled kernels (vsctl/logio/compiled.py), rule by rule."""

from __future__ import annotations

import sys

import numba  # noqa: F401  (loaded, so that a test can take it out of sys.modules and back)
import pytest

import vsctl.jit
from vsctl.logio import compiled


@pytest.fixture
def numba_not_loaded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delitem(sys.modules, "numba")


def test_without_numba_loaded_the_environment_decides(monkeypatch, numba_not_loaded):
    monkeypatch.delenv("NUMBA_DISABLE_JIT", raising=False)
    assert compiled.jit_disabled() is False
    for value, disabled in (("", False), ("0", False), ("1", True), ("yes", True)):
        monkeypatch.setenv("NUMBA_DISABLE_JIT", value)
        assert compiled.jit_disabled() is disabled, value


def test_with_numba_loaded_vsctl_jit_decides_not_the_environment(monkeypatch):
    monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")
    monkeypatch.setattr(vsctl.jit, "JIT_DISABLED", False)
    assert compiled.jit_disabled() is False
    monkeypatch.setenv("NUMBA_DISABLE_JIT", "0")
    monkeypatch.setattr(vsctl.jit, "JIT_DISABLED", True)
    assert compiled.jit_disabled() is True


def test_a_large_channel_takes_the_kernels_a_small_one_not_while_numba_is_not_loaded(
        monkeypatch, numba_not_loaded):
    monkeypatch.delenv("NUMBA_DISABLE_JIT", raising=False)
    assert compiled.MIN_MESSAGES == 5000  # a 5 s channel at 1 kHz
    assert compiled.use_compiled(4999) is False
    assert compiled.use_compiled(5000) is True
    assert compiled.use_compiled(5001) is True
    assert compiled.use_compiled(0) is False
    monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")
    assert compiled.use_compiled(10**6) is False


def test_once_numba_is_loaded_every_channel_takes_the_kernels_unless_the_jit_is_off(
        monkeypatch):
    monkeypatch.setattr(vsctl.jit, "JIT_DISABLED", False)
    assert compiled.use_compiled(0) is True
    assert compiled.use_compiled(1) is True
    monkeypatch.setattr(vsctl.jit, "JIT_DISABLED", True)
    assert compiled.use_compiled(10**6) is False
