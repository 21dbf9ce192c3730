#!/usr/bin/env bash
# Run a dpmc campaign on Kubernetes as N shards, then merge:
#   deploy/k8s/submit.sh CAMPAIGN N [IMAGE]
# The campaign goes in a ConfigMap. Its vessel and WAMIT files must be in the image
# (the Dockerfile copies data/); its `vessel` path must resolve inside it (e.g.
# "/opt/dpmc/data/vessels/drillship-1to40.toml"). Needs kubectl with a namespace where the
# dpmc-results PersistentVolumeClaim (pvc.yaml) exists.
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: $0 CAMPAIGN N [IMAGE]" >&2; exit 2; }
here=$(cd "$(dirname "$0")" && pwd)
campaign=$1; n=$2; image=${3:-ghcr.io/your-org/dpmc:0.1.0}
case $n in ''|*[!0-9]*|0) echo "$0: N must be a whole number of at least 1" >&2; exit 2;; esac
kubectl create configmap dpmc-campaign --from-file=campaign.toml="$campaign" --dry-run=client -o yaml | kubectl apply -f -
# Wait for a Job to complete; stop (non-zero) as soon as it fails instead of waiting out a timeout.
wait_job() {
  while :; do
    state=$(kubectl get "job/$1" -o jsonpath='{.status.conditions[?(@.status=="True")].type}')
    case " $state " in
      *" Complete "*) return 0 ;;
      *" Failed "*) echo "$0: job $1 failed; see kubectl describe job/$1 and kubectl logs -l job-name=$1" >&2; return 1 ;;
    esac
    sleep 30
  done
}
"$here/render.sh" "$n" "$image" | kubectl apply -f -
wait_job dpmc-shards
"$here/render.sh" --merge "$image" | kubectl apply -f -
wait_job dpmc-merge
kubectl logs job/dpmc-merge
