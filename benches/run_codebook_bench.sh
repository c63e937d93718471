#!/usr/bin/env bash
# Issue 5's benchmark in one command: MWK-means on 0.5 M x 7 points into 100 words next
# to scikit-learn's KMeans (benches/run_kmeans_vs_sklearn.sh), then the LGA-BoF of 400
# feature points on SCAPE mesh000 and TOSCA david0 with the anchor-density study
# (benches/run_lgabof_bench.sh). Never fails on a time.
#   benches/run_codebook_bench.sh [data dir, default ../shared/data]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
echo "==== MWK-means vs scikit-learn KMeans ===="
"$here/run_kmeans_vs_sklearn.sh" --reps 3
echo "==== LGA-BoF ===="
"$here/run_lgabof_bench.sh" "$@"
