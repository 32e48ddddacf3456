import os
import sys
import warnings
from pathlib import Path

import highway_env  # noqa: F401  (registers highway-env's envs)

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
warnings.filterwarnings("ignore", message=".*is out of date.*")
