"""`ProgramCache`: a compiled program kept on disk is loaded by a later cache (as a later
process would) without tracing it; another key, other argument shapes or another source
give another program; an entry that cannot be read is compiled again and replaced."""

import jax.numpy as jnp
import numpy as np

from jaxgear import _programs
from jaxgear._programs import ProgramCache, describes_reliably


class _Counted:
    """A new function at each call of `function()` (so that JAX's own in-process caches
    do not hide a trace), counting the traces of all of them."""

    def __init__(self):
        self.traces = []

    def function(self):
        def f(x, y):
            self.traces.append(1)
            return jnp.sin(x) * y

        return f


X, Y = jnp.linspace(0.0, 1.0, 5), jnp.asarray(2.0)


def test_a_kept_program_is_loaded_without_tracing(tmp_path):
    c = _Counted()
    first = ProgramCache(tmp_path).compiled("f", "sin times", c.function(), X, Y)
    assert len(c.traces) == 1
    assert len(list(tmp_path.glob("f-*.pickle"))) == 1
    # a new cache holds nothing in memory, as in a later process
    again = ProgramCache(tmp_path).compiled("f", "sin times", c.function(), X, Y)
    assert len(c.traces) == 1
    np.testing.assert_array_equal(again(X, Y), first(X, Y))
    np.testing.assert_array_equal(again(X, Y), jnp.sin(X) * Y)


def test_another_key_shape_or_source_is_another_program(tmp_path, monkeypatch):
    c = _Counted()
    ProgramCache(tmp_path).compiled("f", "sin times", c.function(), X, Y)
    ProgramCache(tmp_path).compiled("f", "other options", c.function(), X, Y)
    ProgramCache(tmp_path).compiled("f", "sin times", c.function(), jnp.zeros(6), Y)
    monkeypatch.setattr(_programs, "_SOURCE_HASH", ["an edited checkout"])
    ProgramCache(tmp_path).compiled("f", "sin times", c.function(), X, Y)
    assert len(c.traces) == 4
    assert len(list(tmp_path.glob("f-*.pickle"))) == 4


def test_an_unreadable_entry_is_compiled_again(tmp_path):
    c = _Counted()
    ProgramCache(tmp_path).compiled("f", "sin times", c.function(), X, Y)
    (path,) = tmp_path.glob("f-*.pickle")
    path.write_bytes(b"half a file")
    again = ProgramCache(tmp_path).compiled("f", "sin times", c.function(), X, Y)
    assert len(c.traces) == 2
    np.testing.assert_array_equal(again(X, Y), jnp.sin(X) * Y)
    assert ProgramCache(tmp_path).compiled("f", "sin times", c.function(), X, Y) is not None
    assert len(c.traces) == 2  # replaced by a readable one


def test_an_unwritable_directory_still_runs(tmp_path):
    c = _Counted()
    (tmp_path / "file").write_text("")
    compiled = ProgramCache(tmp_path / "file" / "programs").compiled("f", "k", c.function(), X, Y)
    np.testing.assert_array_equal(compiled(X, Y), jnp.sin(X) * Y)


def test_functions_and_addresses_are_no_reliable_name():
    assert describes_reliably("PIDController(rtol=1e-08, atol=1e-10)")
    assert not describes_reliably("PIDController(norm=<function rms_norm>)")
    assert not describes_reliably("Thing(<object at 0x7f00>)")
