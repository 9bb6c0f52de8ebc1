"""`python -m sitl_mock ARGS` is `mavplan sitl ARGS`."""

from sitl_mock.cli import main

if __name__ == "__main__":
    main()
