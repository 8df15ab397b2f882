"""Grasp evaluations per second on one core, and where the time goes (``ubotorch.benchmarks.grasp``).

Usage: ``python benchmarks/grasp_speed.py [object] [n]`` (defaults: bottle, 400 random 2-D poses).
The same numbers are part of ``python -m ubotorch.benchmarks``.
"""

from __future__ import annotations

import sys

from ubotorch.benchmarks.grasp import grasp_speed
from ubotorch.benchmarks.timing import single_thread


def main(object_name: str = "bottle", count: int = 400) -> None:
    with single_thread():
        result = grasp_speed(object_name, count)
    print(f"{object_name}, facet {result['facet']}, thumb {result['thumb']}, {count} random 2-D poses")
    print(f"  {result['grasps_per_second']:.1f} grasp evaluations/s ({result['ms_per_grasp']:.2f} ms each)")
    print(f"  poses: {result['collided']} collide at approach, {result['scored']} scored (>= 2 contacts), "
          f"{result['positive']} with quality > 0")
    for name, ms in result["split_ms"].items():
        print(f"  {name:9s} {ms:6.2f} ms/grasp  {100 * result['split_share'][name]:5.1f} %")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "bottle", int(sys.argv[2]) if len(sys.argv) > 2 else 400)
