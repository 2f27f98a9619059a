#!/usr/bin/env bash
# Fetch stb_image.h (PNG/BMP/TGA decoding for parallel texture loading) into build/deps/stb from
# Debian trixie's libstb-dev (stb_image 2.30, .deb, sha256-checked), never committed: no third-party
# code in the repo. 2.30 carries the 2023 fixes for malformed files that bookworm's 2.27 lacks.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
DEPS=${DEPS:-$ROOT/build/deps}
VER=0.0~git20241109.5c20573+ds-1
DEB=libstb-dev_0.0~git20241109.5c20573+ds-1_amd64.deb
DEB_SHA=36fbe0c268c76daa655180ea3c9933afc41c6449ec5e53ef3d4907b516147650
mkdir -p "$DEPS"
cd "$DEPS"
if ! grep -qs "vxpg: NULL when n == 0" stb/include/stb_image.h; then
  if [ ! -f "$DEB" ]; then
    mkdir -p apt-stb/lists/partial apt-stb/cache/archives/partial apt-stb/parts
    printf 'Types: deb\nURIs: http://deb.debian.org/debian\nSuites: trixie\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' > apt-stb/parts/trixie.sources
    A="-o Dir::Etc::SourceList=/dev/null -o Dir::Etc::SourceParts=$PWD/apt-stb/parts -o Dir::State::Lists=$PWD/apt-stb/lists -o Dir::Cache=$PWD/apt-stb/cache -o APT::Sandbox::User=root"
    apt-get $A update -qq
    apt-get $A download "libstb-dev=$VER"
  fi
  echo "$DEB_SHA  $DEB" | sha256sum -c -
  rm -rf stbx && dpkg-deb -x "$DEB" stbx
  mkdir -p stb/include && cp stbx/usr/include/stb/stb_image.h stb/include/
  rm -rf stbx
  # Fixes found by `make fuzz-smoke` (UBSan), applied to the fetched copy and checked below:
  # stbi__getn copies 0 bytes to a NULL buffer (a zero-length PNG chunk): memcpy(NULL, p, 0) is UB.
  sed -i 's|^      memcpy(buffer, s->img_buffer, n);$|      if (n > 0) memcpy(buffer, s->img_buffer, n);  /* vxpg: NULL when n == 0 */|' \
    stb/include/stb_image.h
fi
grep -q "vxpg: NULL when n == 0" stb/include/stb_image.h || { echo "stb_image.h: patch not applied"; exit 1; }
echo "stb_image: $DEPS/stb/include/stb_image.h"
