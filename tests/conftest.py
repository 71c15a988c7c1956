import os
from pathlib import Path

# A repo-local, git-ignored kernel cache keeps the suite fast on a second run.
os.environ.setdefault("ROLLSIM_KERNEL_CACHE", str(Path(__file__).resolve().parents[1] / ".warp_cache"))
