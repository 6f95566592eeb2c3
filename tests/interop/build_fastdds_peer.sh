#!/usr/bin/env bash
# Builds the Fast DDS peer (tests/interop/fastdds_peer/) into target/fastdds-peer/fastdds_peer
# against Debian 12's libfastrtps-dev 2.9 and libfastcdr-dev 1.0 (installed by .ci/setup).
# Idempotent: does nothing when the binary is newer than every source. Exit status non-zero
# (with the reason on stderr) when the headers, the libraries or a C++ compiler are missing.
# Usage: tests/interop/build_fastdds_peer.sh [OUT_DIR]   (default: <repo>/target/fastdds-peer)
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
src="$root/tests/interop/fastdds_peer"
out="${1:-$root/target/fastdds-peer}"
bin="$out/fastdds_peer"
sources=("$src"/*.cpp "$src"/*.hpp "$0")
if [[ -x "$bin" ]]; then
  stale=0
  for f in "${sources[@]}"; do [[ "$f" -nt "$bin" ]] && stale=1; done
  if ((stale == 0)); then
    echo "fastdds_peer is up to date: $bin" >&2
    exit 0
  fi
fi
cxx="${CXX:-g++}"
command -v "$cxx" >/dev/null || { echo "no C++ compiler ($cxx)" >&2; exit 1; }
for h in /usr/include/fastdds/dds/domain/DomainParticipant.hpp /usr/include/fastcdr/Cdr.h; do
  [[ -f "$h" ]] || { echo "missing $h: install libfastrtps-dev libfastcdr-dev (.ci/setup)" >&2; exit 1; }
done
mkdir -p "$out"
# Build into a temporary name and rename; a failed build also removes the old binary, so the
# tests never run a peer older than its sources.
if ! "$cxx" -std=c++17 -O2 -Wall -Wextra -o "$bin.tmp" "$src"/fastdds_peer.cpp -lfastrtps -lfastcdr -lpthread; then
  rm -f "$bin" "$bin.tmp"
  echo "the Fast DDS peer did not compile" >&2
  exit 1
fi
mv -f "$bin.tmp" "$bin"
echo "built $bin" >&2
