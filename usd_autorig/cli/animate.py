"""``usdautorig animate RIG.usdc TAKE -o ANIM.usdc [--gltf ANIM.glb] [--fps N]`` (placeholder, filled below)."""
NAME = "animate"
HELP = "turn a performance (Live Link Face CSV, per-frame JSON weights, or a video) into an animation of the rig"


def add_arguments(parser) -> None:
    pass


def run(args) -> int:
    return 1
