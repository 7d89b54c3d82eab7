"""fuzz_obj.py: the OBJ reader (with a material library and texture next to it) under atheris."""

import harness


def seeds() -> dict[str, bytes]:
    return {
        "quad.obj": b"mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0.1\nv 0 1 0.2\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                    b"vn 0 0 1\nusemtl skin\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf -4 -2 -1\n",
        "tri.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1//1 2//1 4//1\n",
    }


if __name__ == "__main__":
    harness.run(".obj", seeds)
