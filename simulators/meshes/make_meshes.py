"""Writes the two mesh-file objects of the grasp study beyond the paper (``ubotorch reproduce beyond``).

- ``bunny.obj``: the Stanford bunny as PyBullet ships it (``pybullet_data/bunny.obj``, one
  watertight component), scaled by 0.05 to a hand-sized 46 x 99 x 72 mm and moved to stand on z = 0.
- ``carton.obj``: a 55 x 40 x 110 mm box (a juice carton), standing on z = 0.

Run ``python simulators/meshes/make_meshes.py`` to rewrite them; the simulator loads the files
(``simulators.objects.shapes.load_mesh``) like any user's mesh.
"""
from pathlib import Path

import numpy as np
import pybullet_data
import trimesh

HERE = Path(__file__).resolve().parent


def _stand(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    low, high = mesh.bounds
    mesh.apply_translation([-(low[0] + high[0]) / 2, -(low[1] + high[1]) / 2, -low[2]])
    return mesh


def main() -> None:
    bunny = trimesh.load(Path(pybullet_data.getDataPath()) / "bunny.obj", force="mesh", process=True)
    bunny.apply_scale(0.05)
    # pybullet_data's bunny has y up; turn it so that it stands on z = 0 like the procedural objects.
    bunny.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    carton = trimesh.creation.box(extents=(0.055, 0.040, 0.110))
    for name, mesh in (("bunny", bunny), ("carton", carton)):
        mesh = _stand(mesh)
        assert mesh.is_watertight, name
        mesh.export(HERE / f"{name}.obj")


if __name__ == "__main__":
    main()
