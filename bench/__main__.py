import sys

from bench.cli import main

if __name__ == "__main__":  # the runner's forkserver children import this module too
    sys.exit(main())
