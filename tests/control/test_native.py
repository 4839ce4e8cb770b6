"""Native compilation of CasADi functions: same numbers as the interpreter, built once per machine."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ballbotnav.control import native

NATIVE_TOL = 1e-12


def _function() -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("native_probe", [x], [ca.sin(x) * ca.exp(x[0])], ["x"], ["y"])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    try:
        native._compiler()
    except native.NativeCompileError as exc:
        pytest.skip(str(exc))
    return tmp_path / "ballbotnav" / "native"


def test_compiled_function_matches_the_interpreter(cache) -> None:
    function = _function()
    compiled = native.compile_native(function)
    x = np.array([0.3, -1.2, 2.0])
    assert np.allclose(np.asarray(compiled(x)), np.asarray(function(x)), atol=NATIVE_TOL, rtol=0)
    assert compiled.name_in() == ["x"] and compiled.name_out() == ["y"]


def test_second_compile_loads_the_cached_object(cache, monkeypatch) -> None:
    native.compile_native(_function())
    assert len(list(cache.glob("native_probe-*.so"))) == 1

    def no_compiler(*args: object) -> None:
        raise AssertionError("compiled again although the shared object was cached")

    monkeypatch.setattr(native, "_build", no_compiler)
    native.compile_native(_function())


def test_a_damaged_cache_entry_is_removed_and_reported(cache) -> None:
    native.compile_native(_function())
    (entry,) = cache.glob("native_probe-*.so")
    entry.write_bytes(b"not a shared object")
    with pytest.raises(native.NativeCompileError, match="cannot load"):
        native.compile_native(_function())
    assert not entry.exists()
    native.compile_native(_function())  # rebuilt


def test_compiler_failure_is_an_error_not_a_crash(cache, monkeypatch) -> None:
    monkeypatch.setenv("CC", "false")
    with pytest.raises(native.NativeCompileError, match="failed"):
        native.compile_native(_function())
    assert not any(p.name.endswith(".tmp") for p in cache.iterdir())
