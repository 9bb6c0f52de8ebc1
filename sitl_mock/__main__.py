"""`python -m sitl_mock ARGS` is `mavplan sitl ARGS`."""

import sys

from groundstation.cli import main

if __name__ == "__main__":
    main(["sitl", *sys.argv[1:]], prog_name="python -m sitl_mock")
