#!/usr/bin/env bash
# Install the external consumers the test suite drives, all under $REPO/.tools/
# (gitignored). Idempotent: a second run only checks what is there.
#   - tinygltf (Debian libtinygltf-dev + nlohmann-json3-dev) -> system headers and library
#   - Khronos glTF-Validator (npm)            -> .tools/node/node_modules/gltf-validator
#   - Blender as a Python module (PyPI bpy)   -> .tools/bpy-venv (needs numpy<2, so its own venv)
#   - Chromium and its WebDriver (Debian chromium, chromium-driver) -> the batch summary page, headless
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TOOLS="$REPO/.tools"
mkdir -p "$TOOLS"

# --- tinygltf ---------------------------------------------------------------
# (tiny_gltf.h includes nlohmann/json.hpp; the implementation is in libtinygltf)
if [ ! -f /usr/include/tiny_gltf.h ] || [ ! -f /usr/include/nlohmann/json.hpp ]; then
    if command -v apt-get >/dev/null; then
        export DEBIAN_FRONTEND=noninteractive
        apt-get install -y libtinygltf-dev nlohmann-json3-dev || \
            { apt-get update && apt-get install -y libtinygltf-dev nlohmann-json3-dev; }
    else
        echo "consumers.sh: no apt-get; install tinygltf headers yourself" >&2
    fi
fi
command -v g++ >/dev/null || { export DEBIAN_FRONTEND=noninteractive; apt-get install -y g++ || { apt-get update && apt-get install -y g++; }; }

# --- Chromium (tests/batch opens index.html headless, through Selenium) -----------
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y chromium chromium-driver || { apt-get update && apt-get install -y chromium chromium-driver; }
fi

# --- glTF-Validator -----------------------------------------------------------
VALIDATOR_VERSION="2.0.0-dev.3.10"
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y nodejs npm || { apt-get update && apt-get install -y nodejs npm; }
fi
if [ ! -f "$TOOLS/node/node_modules/gltf-validator/package.json" ] || \
   ! grep -q "\"version\": \"$VALIDATOR_VERSION\"" "$TOOLS/node/node_modules/gltf-validator/package.json"; then
    mkdir -p "$TOOLS/node"
    [ -f "$TOOLS/node/package.json" ] || echo '{"name": "usd-autorig-tools", "private": true}' > "$TOOLS/node/package.json"
    npm install --prefix "$TOOLS/node" --no-audit --no-fund "gltf-validator@$VALIDATOR_VERSION"
fi

# --- Blender (bpy) ------------------------------------------------------------
BPY_VERSION="5.0.1"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null || PY=python3
if [ ! -x "$TOOLS/bpy-venv/bin/python" ] || \
   ! "$TOOLS/bpy-venv/bin/python" -c "import bpy, sys; sys.exit(0 if bpy.app.version_string.startswith('${BPY_VERSION%.*}') else 1)" >/dev/null 2>&1; then
    rm -rf "$TOOLS/bpy-venv"
    "$PY" -m venv "$TOOLS/bpy-venv"
    "$TOOLS/bpy-venv/bin/pip" install --quiet --upgrade pip
    "$TOOLS/bpy-venv/bin/pip" install --quiet "bpy==$BPY_VERSION" "numpy<2"
fi
echo "consumers.sh: tinygltf, chromium, gltf-validator $VALIDATOR_VERSION, bpy $BPY_VERSION ready under $TOOLS"
