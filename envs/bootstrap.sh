#!/usr/bin/env bash
# Set up what `make run` / `make test` need, and nothing more:
#   1. system libraries the binary wheels load (only installed when run as root
#      on Debian/Ubuntu; otherwise a missing one is reported),
#   2. a virtual environment .venv with the pinned stack from envs/requirements.txt
#      and meshtrack itself (editable),
#   3. the report player's three.js bundle (needs npm; without it the reports have no player).
# A second run finds everything in place and returns in well under a second.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${VENV:-.venv}
REQ=envs/requirements.txt
# Packages the wheels need at run time: open3d (libusb, GL, X11, fontconfig,
# udev), opencv / pymeshlab (libgomp, GL), venv support for the system python.
SYS_PKGS=(libusb-1.0-0 libgl1 libegl1 libopengl0 libglx0 libgomp1 libx11-6
          libfontconfig1 libfreetype6 libudev1 libglib2.0-0)
# Extra system packages asked for by the caller (e.g. SLURM for the tests).
EXTRA_PKGS=(${MESHTRACK_EXTRA_PKGS:-})

have_pkg() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "ok installed"; }

system_libs() {
  command -v dpkg-query >/dev/null 2>&1 || { echo "bootstrap: not a Debian/Ubuntu system; make sure ${SYS_PKGS[*]} (or equivalents) are installed" >&2; return 0; }
  local missing=()
  for p in "${SYS_PKGS[@]}" "${EXTRA_PKGS[@]}"; do have_pkg "$p" || missing+=("$p"); done
  if ! python_bin >/dev/null || ! "$(python_bin)" -c 'import ensurepip, venv' >/dev/null 2>&1; then
    missing+=(python3-venv)
    local pyver; pyver=$("$(python_bin)" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")' 2>/dev/null || true)
    [ -n "$pyver" ] && missing+=("python${pyver}-venv")
  fi
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" != 0 ]; then
    echo "bootstrap: missing system packages: ${missing[*]}; install them (as root: apt-get install ${missing[*]})" >&2
    return 0
  fi
  echo "bootstrap: installing system packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null 2>&1 || {
    apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
  }
}

python_bin() {
  for c in ${PYTHON:-} python3.11 python3; do
    if command -v "$c" >/dev/null 2>&1 && "$c" -c 'import sys; sys.exit(sys.version_info[:2] < (3, 11))' 2>/dev/null; then
      command -v "$c"; return 0
    fi
  done
  return 1
}

venv() {
  local stamp="$VENV/.meshtrack-stamp"
  local want; want=$(cat "$REQ" pyproject.toml | sha256sum | cut -c1-16)
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$VENV/bin/python" ]; then
    return 0
  fi
  local py; py=$(python_bin) || { echo "bootstrap: Python >= 3.11 not found (set PYTHON=...)" >&2; exit 1; }
  [ -x "$VENV/bin/python" ] || { echo "bootstrap: creating $VENV with $py"; "$py" -m venv "$VENV"; }
  echo "bootstrap: installing the pinned stack into $VENV (first run only)"
  "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
  "$VENV/bin/python" -m pip install -q -r "$REQ"
  "$VENV/bin/python" -m pip install -q --no-deps -e .
  "$VENV/bin/python" -c 'import open3d, pycolmap, cv2, pymeshlab, trimesh, scipy, OpenEXR, skimage, matplotlib, snakemake' \
    || { echo "bootstrap: the environment does not import; see the error above" >&2; exit 1; }
  echo "$want" > "$stamp"
}

# The report's 3D player: three.js pinned in envs/player/package-lock.json (npm ci checks every
# tarball against its sha512 there), bundled with esbuild into one classic script in
# $VENV/share/meshtrack/player/ (the report copies it; nothing is fetched when the pipeline runs).
player_bundle() {
  local dest="$VENV/share/meshtrack/player" stamp
  stamp=$(cat envs/player/package.json envs/player/package-lock.json envs/player/entry.js | sha256sum | cut -c1-16)
  if [ -f "$dest/.stamp" ] && [ "$(cat "$dest/.stamp")" = "$stamp" ] && [ -f "$dest/three.player.js" ]; then
    return 0
  fi
  command -v npm >/dev/null 2>&1 || { echo "bootstrap: npm not found: the report pages get no 3D player (install Node.js/npm and run again)" >&2; return 0; }
  echo "bootstrap: building the report player's three.js bundle (first run only)"
  local tmp; tmp=$(mktemp -d)
  cp envs/player/package.json envs/player/package-lock.json envs/player/entry.js "$tmp/"
  (cd "$tmp" && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error >/dev/null \
     && ./node_modules/.bin/esbuild entry.js --bundle --format=iife --minify --legal-comments=inline \
          --log-level=warning --outfile=three.player.js) \
    || { rm -rf "$tmp"; echo "bootstrap: could not build the player bundle (see above)" >&2; exit 1; }
  mkdir -p "$dest"
  cp "$tmp/three.player.js" "$dest/three.player.js"
  cp "$tmp/node_modules/three/LICENSE" "$dest/LICENSE"
  node -e 'process.stdout.write(require(process.argv[1]).version)' "$tmp/node_modules/three/package.json" > "$dest/VERSION"
  rm -rf "$tmp"
  echo "$stamp" > "$dest/.stamp"
}

system_libs
venv
player_bundle
