#!/bin/sh
# Puts back the grown fuzz corpora that were taken out of the tree on 2026-12-25 (13,160
# libFuzzer inputs of calib_opencv, calib_ros, launch_config, map_yaml and rig, 55 MB): they
# stay in git history at the commit below. Run from anywhere inside a clone (a shallow clone
# fetches that commit first). Existing files are overwritten with the same content; nothing
# else is touched.
#
#   fuzz/scripts/restore_corpora.sh [TARGET...]     (default: all five)
set -eu
FULL=a1ad3aeb1e93ee942d70842117fb343594038864
cd "$(git rev-parse --show-toplevel)"
targets=${*:-"calib_opencv calib_ros launch_config map_yaml rig"}
if ! git cat-file -e "$FULL^{commit}" 2>/dev/null; then
    git fetch --quiet origin "$FULL"
fi
for t in $targets; do
    git archive "$FULL" "fuzz/corpus/$t" | tar -xf -
    echo "fuzz/corpus/$t: $(ls "fuzz/corpus/$t" | wc -l) files"
done
