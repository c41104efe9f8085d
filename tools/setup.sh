#!/usr/bin/env bash
# One-command, idempotent set-up of the workspace (called by `make setup`, `make demo`,
# `make test`):
#   1. Debian packages the wheels need at run time (installed when missing),
#   2. .venv with the pinned Python dependencies (ROS 2 Jazzy wheels, torch, open3d, ...),
#   3. agg_msgs (and tf2_msgs' TFMessage, which has no wheel) generated with rosidl into .venv,
#   4. the project's Python packages installed editable.
# Each step is skipped when a stamp shows its inputs unchanged, so a second run takes seconds.
# Afterwards `.venv/bin/agg ...` works with no sourcing.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${AGG_VENV:-$ROOT/.venv}"
PYTHON_BOOT="${PYTHON:-python3}"
STAMPS="$VENV/.agg-stamps"
log() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] error: %s\n' "$*" >&2; exit 1; }

digest() { { cat "$@" 2>/dev/null || true; } | sha256sum | cut -d" " -f1; }
stamp_ok() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp_set() { mkdir -p "$STAMPS"; printf '%s' "$2" > "$STAMPS/$1"; }

# --- 1. Debian packages --------------------------------------------------------------
# open3d needs libusb, libGL and libgomp; cmake/g++ build agg_msgs; iproute2 for the
# two-host tests (network namespaces).
DEB_PACKAGES=(libusb-1.0-0 libgl1 libgomp1 libglib2.0-0 cmake g++ make iproute2)
missing=()
for pkg in "${DEB_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
    log "installing Debian packages: ${missing[*]}"
    apt-get update -qq >/dev/null || die "apt-get update failed; install by hand: ${missing[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null \
      || die "apt-get install failed; install by hand: ${missing[*]}"
  elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
    log "installing Debian packages with sudo: ${missing[*]}"
    sudo apt-get update -qq >/dev/null && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null \
      || die "apt-get install failed; install by hand: ${missing[*]}"
  else
    die "missing Debian packages ${missing[*]} and no root to install them: run 'sudo apt-get install ${missing[*]}'"
  fi
fi

# --- 2. virtual environment ------------------------------------------------------------
if [ ! -x "$VENV/bin/python" ]; then
  "$PYTHON_BOOT" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' \
    || die "Python 3.11 is required (ROS 2 Jazzy wheels are cp311); set PYTHON=/path/to/python3.11"
  log "creating $VENV"
  "$PYTHON_BOOT" -m venv "$VENV"
fi
PY="$VENV/bin/python"
REQ_DIGEST="$(digest "$ROOT/requirements.txt" "$ROOT/constraints.txt")"
if ! stamp_ok requirements "$REQ_DIGEST"; then
  log "installing pinned Python dependencies (first run: a few minutes)"
  mkdir -p "$ROOT/build"
  "$PY" -m pip install -q --disable-pip-version-check -r "$ROOT/requirements.txt" -c "$ROOT/constraints.txt" \
    > "$ROOT/build/pip.log" 2>&1 || { grep -v "WARNING: Location" "$ROOT/build/pip.log" | tail -30 >&2; die "pip install failed (log: build/pip.log)"; }
  stamp_set requirements "$REQ_DIGEST"
fi

# --- 3. agg_msgs with rosidl (and tf2_msgs where no ROS install brings it) -------------------
# build_interfaces NAME SOURCE_DIR [cmake args]: an interface package configured, built and
# installed into the venv prefix with the real rosidl route; logs in build/NAME.
build_interfaces() {
  local name="$1" source="$2"; shift 2
  log "building $name with rosidl into $VENV"
  local build="$ROOT/build/$name"
  rm -rf "$build"; mkdir -p "$build"
  (
    cd "$build"
    export AMENT_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH"
    cmake "$source" -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" -DPython3_EXECUTABLE="$PY" \
      -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release "$@" > cmake.log 2>&1 || { tail -30 cmake.log >&2; exit 1; }
    cmake --build . -j"$(nproc)" > build.log 2>&1 || { tail -30 build.log >&2; exit 1; }
    cmake --install . > install.log 2>&1 || { tail -30 install.log >&2; exit 1; }
  ) || die "$name did not build (logs in build/$name)"
}

MSG_DIGEST="$(digest "$ROOT"/src/agg_msgs/CMakeLists.txt "$ROOT"/src/agg_msgs/package.xml \
  "$ROOT"/src/agg_msgs/cmake/* "$ROOT"/src/agg_msgs/msg/* "$ROOT"/src/agg_msgs/srv/* \
  <(printf '%s' "$REQ_DIGEST"))"
if ! stamp_ok agg_msgs "$MSG_DIGEST" || ! "$PY" -c 'import agg_msgs.msg' 2>/dev/null; then
  build_interfaces agg_msgs "$ROOT/src/agg_msgs"
  "$PY" -c 'from agg_msgs.msg import Instance2DArray' || die "agg_msgs built but does not import"
  stamp_set agg_msgs "$MSG_DIGEST"
fi

# No Jazzy wheel of tf2_msgs exists; third_party/tf2_msgs is its TFMessage definition (same
# type hash as ros2/geometry2's, so it talks to tf2 on the wire). A rig from apt has the real one.
TF_DIGEST="$(digest "$ROOT"/third_party/tf2_msgs/CMakeLists.txt "$ROOT"/third_party/tf2_msgs/package.xml \
  "$ROOT"/third_party/tf2_msgs/msg/* <(printf '%s' "$MSG_DIGEST"))"
if ! stamp_ok tf2_msgs "$TF_DIGEST" || ! "$PY" -c 'import tf2_msgs.msg' 2>/dev/null; then
  build_interfaces tf2_msgs "$ROOT/third_party/tf2_msgs" -DAGG_MSGS_SOURCE_DIR="$ROOT/src/agg_msgs"
  "$PY" -c 'from tf2_msgs.msg import TFMessage' || die "tf2_msgs built but does not import"
  stamp_set tf2_msgs "$TF_DIGEST"
fi

# --- 4. the project's Python packages, editable -------------------------------------------
PY_PACKAGES=(agg_core agg_ros agg_tools agg_capture agg_segment2d agg_recon3d agg_seg3d agg_complete agg_eval)
PKG_FILES=()
for pkg in "${PY_PACKAGES[@]}"; do PKG_FILES+=("$ROOT/src/$pkg/setup.py" "$ROOT/src/$pkg/setup.cfg" "$ROOT/src/$pkg/package.xml"); done
PKG_DIGEST="$(digest "${PKG_FILES[@]}" <(printf '%s' "$REQ_DIGEST"))"
if ! stamp_ok packages "$PKG_DIGEST" || [ ! -x "$VENV/bin/agg" ]; then
  log "installing the project's packages (editable)"
  args=()
  for pkg in "${PY_PACKAGES[@]}"; do args+=(-e "$ROOT/src/$pkg"); done
  mkdir -p "$ROOT/build"
  "$PY" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation "${args[@]}" \
    > "$ROOT/build/pip-editable.log" 2>&1 || { tail -30 "$ROOT/build/pip-editable.log" >&2; die "editable install failed"; }
  stamp_set packages "$PKG_DIGEST"
fi

log "ready: $VENV/bin/agg"
