#!/usr/bin/env bash
# Print the shards Job for N shards and IMAGE (completions, parallelism and DPMC_SHARDS set
# together), or with --merge the merge Job for IMAGE:
#   deploy/k8s/render.sh N [IMAGE]   |   deploy/k8s/render.sh --merge [IMAGE]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
default=ghcr.io/your-org/dpmc:0.1.0
if [ "${1:-}" = --merge ]; then
  sed -e "s#$default#${2:-$default}#" "$here/merge-job.yaml"
  exit 0
fi
n=${1:?usage: $0 N [IMAGE]}
case $n in *[!0-9]*|0) echo "$0: N must be a whole number of at least 1, not '$n'" >&2; exit 2;; esac
sed -e "s/^  completions: 8$/  completions: $n/" -e "s/^  parallelism: 8$/  parallelism: $n/" \
    -e "/name: DPMC_SHARDS/{n;s/value: \"8\"/value: \"$n\"/}" \
    -e "s#$default#${2:-$default}#" "$here/shards-job.yaml"
