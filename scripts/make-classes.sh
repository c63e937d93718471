#!/bin/sh
# Writes the recognition harness's folders for the data in ../shared/data (issue 24):
# each is a folder with `meshes` (a symbolic link to the data's meshes: nothing is
# copied) and `classes.csv` (`shape,class`), outside the repository.
#
#   scripts/make-classes.sh [DATA_DIR] [OUT_DIR]
#
# DATA_DIR defaults to ../shared/data beside the repository, OUT_DIR to
# ../recog-data. Writes:
#   OUT_DIR/tosca           9 classes: the shape name without its number (cat0 -> cat)
#   OUT_DIR/faust_r-person  10 classes: person p = shapes 10p .. 10p+9 (tr_reg_NNN: NNN / 10)
#   OUT_DIR/faust_r-pose    10 classes: pose = shape number mod 10
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
data=${1:-$here/../shared/data}
out=${2:-$here/../recog-data}
data=$(cd "$data" && pwd)
mkdir -p "$out"
out=$(cd "$out" && pwd)

setup() { # name source-set
    mkdir -p "$out/$1"
    ln -sfn "$data/$2/meshes" "$out/$1/meshes"
    echo "shape,class" > "$out/$1/classes.csv"
}

setup tosca tosca
for f in "$data"/tosca/meshes/*.ply; do
    s=$(basename "$f" .ply)
    echo "$s,$(echo "$s" | sed 's/[0-9]*$//')" >> "$out/tosca/classes.csv"
done

setup faust_r-person faust_r
setup faust_r-pose faust_r
for f in "$data"/faust_r/meshes/tr_reg_*.ply; do
    s=$(basename "$f" .ply)
    n=$(echo "$s" | sed 's/^tr_reg_0*//')
    n=${n:-0}
    echo "$s,person$((n / 10))" >> "$out/faust_r-person/classes.csv"
    echo "$s,pose$((n % 10))" >> "$out/faust_r-pose/classes.csv"
done

for d in tosca faust_r-person faust_r-pose; do
    echo "$out/$d: $(($(wc -l < "$out/$d/classes.csv") - 1)) shapes, \
$(tail -n +2 "$out/$d/classes.csv" | cut -d, -f2 | sort -u | wc -l) classes"
done
