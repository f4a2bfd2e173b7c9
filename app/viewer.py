"""`dante-viewer`: placeholder until the viewer lands."""
import sys


def main(argv=None) -> int:
    print("dante-viewer: the viewer is not built yet; use `dante info cocktail`", file=sys.stderr)
    return 1
