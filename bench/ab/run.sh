#!/bin/bash
# bench/ab/run.sh OLD [slices] [rays] [tricubic|trilinear]
#
# The grid medium's stepping of commit OLD against this tree's build/, in one process (ab.cpp):
# OLD's lib/ sources that the grid medium needs are compiled with -Dgrin=grin_old, so both builds
# link into one program. Prints both rates and the median of the per-slice ratios new/old, and
# whether the two builds' end points are equal bit for bit. Needs build/ (scripts/setup).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
old=${1:?usage: bench/ab/run.sh OLD-COMMIT [slices] [rays] [tricubic|trilinear]}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
git -C "$root" archive "$old" lib | tar -x -C "$work"
flags=(-std=c++17 -O3 -DNDEBUG -fno-math-errno -fPIC)
objs=()
for f in grin/media/vdb.cpp grin/medium.cpp grin/media/voxelize.cpp grin/file.cpp grin/integrators.cpp; do
  o="$work/$(basename "$f" .cpp).o"
  g++ "${flags[@]}" -Dgrin=grin_old -I"$work/lib" -c "$work/lib/$f" -o "$o"
  objs+=("$o")
done
g++ "${flags[@]}" -Dgrin=grin_old -I"$work/lib" -I"$here" -c "$here/old_api.cpp" -o "$work/old_api.o"
g++ "${flags[@]}" -c "$here/old_stub.cpp" -o "$work/old_stub.o"
g++ -shared -o "$work/libgrin_old.so" "${objs[@]}" "$work/old_api.o" "$work/old_stub.o" -lopenvdb -ltbb -lImath-3_1
g++ "${flags[@]}" -I"$root/lib" -I"$here" -I"$root/bench" "$here/ab.cpp" "$root/bench/grid_steps.cpp" -o "$work/ab" \
  -L"$root/build/lib" -lgrin_core \
  -L"$work" -lgrin_old -lopenvdb -ltbb -lImath-3_1 -Wl,-rpath,"$root/build/lib:$work"
"$work/ab" "${2:-30}" "${3:-20}" "${4:-tricubic}"
