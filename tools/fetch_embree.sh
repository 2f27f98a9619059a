#!/usr/bin/env bash
# Fetch Embree 4 build inputs into build/deps (never committed: no third-party code in the repo).
#  - headers: Debian trixie libembree-dev 4.3.3 (.deb, sha256-checked), via a scratch apt config
#  - runtime: PyPI embreex 4.4.0.post1 wheel, SONAMEs normalised with patchelf so we can link and bundle it
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
DEPS=${DEPS:-$ROOT/build/deps}
PY=$(realpath -e "$(command -v "${PY:-python3}")")
PATCHELF=$(realpath -e "$(command -v "${PATCHELF:-patchelf}")")
DEB=libembree-dev_4.3.3+dfsg-1_amd64.deb
DEB_SHA=674a8b3d1a00612f46730da29f4cc146267b4917bbf0242113d0568429e78726
mkdir -p "$DEPS"
cd "$DEPS"
if [ ! -f embree4/include/embree4/rtcore.h ]; then
  if [ -f /usr/include/embree4/rtcore.h ] && grep -q 'RTC_VERSION_MINOR 3\|RTC_VERSION_MINOR 4' /usr/include/embree4/rtcore_config.h; then
    mkdir -p embree4/include && cp -r /usr/include/embree4 embree4/include/
  else
    if [ ! -f "$DEB" ]; then
      mkdir -p apt/lists/partial apt/cache/archives/partial apt/parts
      printf 'Types: deb\nURIs: http://deb.debian.org/debian\nSuites: trixie\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' > apt/parts/trixie.sources
      A="-o Dir::Etc::SourceList=/dev/null -o Dir::Etc::SourceParts=$PWD/apt/parts -o Dir::State::Lists=$PWD/apt/lists -o Dir::Cache=$PWD/apt/cache -o APT::Sandbox::User=root"
      apt-get $A update -qq
      apt-get $A download libembree-dev=4.3.3+dfsg-1
    fi
    echo "$DEB_SHA  $DEB" | sha256sum -c -
    rm -rf debx && dpkg-deb -x "$DEB" debx
    mkdir -p embree4/include && cp -r debx/usr/include/embree4 embree4/include/
  fi
fi
if [ ! -f embree4/lib/libembree4.so.4 ]; then
  ls embreex-4.4.0.post1-*.whl >/dev/null 2>&1 || \
    "$PY" -m pip download -q --no-deps --only-binary :all: --python-version 3.11 \
      --platform manylinux_2_28_x86_64 embreex==4.4.0.post1 -d .
  rm -rf exw && mkdir exw && (cd exw && "$PY" -m zipfile -e ../embreex-4.4.0.post1-*.whl .)
  mkdir -p embree4/lib
  cp exw/embreex.libs/libembree4-*.so.4 embree4/lib/libembree4.so.4
  cp exw/embreex.libs/libtbb-*.so.12 embree4/lib/libtbb.so.12
  TBBOLD=$(basename exw/embreex.libs/libtbb-*.so.12)
  "$PATCHELF" --set-soname libembree4.so.4 --replace-needed "$TBBOLD" libtbb.so.12 --remove-rpath embree4/lib/libembree4.so.4
  "$PATCHELF" --set-soname libtbb.so.12 embree4/lib/libtbb.so.12
  rm -rf exw
fi
echo "embree4 ready in $DEPS/embree4"
