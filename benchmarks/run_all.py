"""Run every benchmark in one process group and print their tables one after another.

pip install -e ".[benchmarks]" && python benchmarks/run_all.py
"""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent
SCRIPTS = [
    ["xland_single.py"],
    ["xland_batched.py"],
    ["kinetix_overhead.py"],
    ["memory.py", "--steps", "1000000"],
]


def main() -> None:
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, {platform.platform()}")
    for script in SCRIPTS:
        print(f"\n## {' '.join(script)}", flush=True)
        subprocess.run([sys.executable, str(HERE / script[0]), *script[1:]], check=True)


if __name__ == "__main__":
    main()
