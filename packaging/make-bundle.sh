#!/usr/bin/env bash
# Assembles the aarch64 bundle; runs inside the sid build chroot (called by .ci/aarch64).
#   make-bundle.sh VERSION JAZZY_BIN HUMBLE_BIN OUT_DIR
# writes OUT_DIR/brule-VERSION-aarch64.tar.gz holding brule-VERSION-aarch64/ with
#   brule                 the wrapper (packaging/brule): runs from any directory
#   bin/brule-jazzy       default build (ROS 2 Iron and newer wire format)
#   bin/brule-humble      --no-default-features --features humble
#   lib/                  every shared library the two need, and sid's dynamic loader
#                         ld-linux-aarch64.so.1 (the libraries need glibc 2.43; JetPack 5 has 2.31)
#   calib/ maps/ launch-configs/   as in the repository
#   systemd/brule.service, install.sh, LIBRARIES (what is in lib/ and from which package)
# Run from the source tree's root. SOURCE_DATE_EPOCH (the last commit's time) dates the files.
set -euo pipefail
version=$1 jazzy=$2 humble=$3 out=$4
name="brule-$version-aarch64"
stage="$out/stage"
dir="$stage/$name"
rm -rf "$stage"
mkdir -p "$dir/bin" "$dir/lib" "$dir/systemd"

LOADER=/lib/ld-linux-aarch64.so.1
for v in jazzy humble; do
  src=$jazzy
  [[ $v == humble ]] && src=$humble
  aarch64-linux-gnu-strip --strip-debug -o "$dir/bin/brule-$v" "$src"
  # Libraries next to the binary even when started without the wrapper's --library-path.
  patchelf --set-rpath '$ORIGIN/../lib' "$dir/bin/brule-$v"
done

# The libraries, as the arm64 loader resolves them (run under qemu; `--list` is ldd).
libs=$(for v in jazzy humble; do
  qemu-aarch64 "$LOADER" --list "$dir/bin/brule-$v"
done | sed -n 's/^[[:space:]]*\([^ ]*\) => \(\/[^ ]*\) (0x.*/\2/p' | sort -u)
[[ -n "$libs" ]] || { echo "make-bundle: the loader listed no libraries" >&2; exit 1; }
: >"$dir/LIBRARIES"
for l in $libs; do
  cp -L "$l" "$dir/lib/$(basename "$l")"
  pkg=$(dpkg -S "$l" 2>/dev/null | head -1 | cut -d: -f1,2 || true)
  [[ -n $pkg ]] || pkg=$(dpkg -S "$(readlink -f "$l")" 2>/dev/null | head -1 | cut -d: -f1,2 || true)
  echo "$(basename "$l") ${pkg:-?}" >>"$dir/LIBRARIES"
done
cp -L "$LOADER" "$dir/lib/ld-linux-aarch64.so.1"
echo "ld-linux-aarch64.so.1 $(dpkg -S "$(readlink -f $LOADER)" 2>/dev/null | head -1 | cut -d: -f1,2)" >>"$dir/LIBRARIES"
sort -o "$dir/LIBRARIES" "$dir/LIBRARIES"

cp -r calib maps launch-configs "$dir/"
install -m 755 packaging/brule "$dir/brule"
install -m 755 packaging/install.sh "$dir/install.sh"
install -m 644 packaging/brule.service "$dir/systemd/brule.service"
echo "$version" >"$dir/VERSION"

# Reproducible archive: sorted names, fixed owner and times.
epoch=${SOURCE_DATE_EPOCH:-0}
tar --sort=name --owner=0 --group=0 --numeric-owner --mtime="@$epoch" -C "$stage" -czf "$out/$name.tar.gz" "$name"
echo "$out/$name.tar.gz: $(du -sh "$dir" | cut -f1) unpacked, $(ls "$dir/lib" | wc -l) files in lib/"
