"""Importing jaxgear starts no JAX backend: the command line and the benchmark set
`XLA_FLAGS` (one device per core) after importing it, which only works if no array was
created at import (for example a default option object built at class definition)."""

import subprocess
import sys


def test_importing_jaxgear_starts_no_backend():
    code = (
        "import jaxgear, jaxgear.plot, jaxgear._cli._app\n"
        "from jax._src import xla_bridge\n"
        "assert not xla_bridge._backends, 'a JAX backend started at import'\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "ok"
