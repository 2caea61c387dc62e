"""`python -m jaxgear`: the command line (`jaxgear._cli`)."""

from jaxgear._cli import main


if __name__ == "__main__":
    main()
