"""`python3 -m ibrsim OUT_DIR [--only fig13 ...]`: write the paper's figures (see ibrsim.figures)."""
import sys

from .figures import main

sys.exit(main(sys.argv[1:]))
