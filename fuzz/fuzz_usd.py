"""fuzz_usd.py: the USD reader (USDA text: meshes, transforms, primvars, materials) under atheris."""

import harness

_QUAD = b'''#usda 1.0
(
    defaultPrim = "Head"
    metersPerUnit = 0.01
    upAxis = "Y"
)

def Xform "Head"
{
    double3 xformOp:translate = (0, 1, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]

    def Mesh "skin"
    {
        int[] faceVertexCounts = [4, 3]
        int[] faceVertexIndices = [0, 1, 2, 3, 0, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0.2), (0, 1, 0.1)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
        color3f[] primvars:displayColor = [(0.8, 0.6, 0.5)]
        uniform token orientation = "leftHanded"
    }
}
'''


def seeds() -> dict[str, bytes]:
    return {"quad.usda": _QUAD}


if __name__ == "__main__":
    harness.run(".usda", seeds)
