"""fuzz_ply.py: the PLY reader (ASCII and binary headers and bodies) under atheris."""

import struct

import harness


def seeds() -> dict[str, bytes]:
    head = "ply\nformat {fmt} 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n" \
           "property uchar red\nproperty uchar green\nproperty uchar blue\n" \
           "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0.2), (0, 1, 0.1)]
    ascii_body = "".join(f"{x} {y} {z} 200 100 50\n" for x, y, z in points) + "3 0 1 2\n3 0 2 3\n"
    binary = b"".join(struct.pack("<fffBBB", *p, 200, 100, 50) for p in points)
    binary += struct.pack("<Biii", 3, 0, 1, 2) + struct.pack("<Biii", 3, 0, 2, 3)
    return {"ascii.ply": (head.format(fmt="ascii") + ascii_body).encode(),
            "binary.ply": head.format(fmt="binary_little_endian").encode() + binary}


if __name__ == "__main__":
    harness.run(".ply", seeds)
