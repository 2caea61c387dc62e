"""`python -m jaxgear` and the `jaxgear` command: the command line (`jaxgear._cli._app`).

`jaxgear --version` is answered here, without importing the commands (and so JAX), which
takes seconds; everything else goes to `jaxgear._cli._app.main`."""

import sys


def main() -> None:
    """The `jaxgear` entry point."""
    if sys.argv[1:] == ["--version"]:
        from jaxgear import __version__

        print(f"jaxgear {__version__}")
        return
    from jaxgear._cli._app import main as commands

    commands()


if __name__ == "__main__":
    main()
