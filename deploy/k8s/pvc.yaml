# Shared storage for the campaign's shards and the merged result (ReadWriteMany: every shard pod
# and the merge pod mount it). Size it for realisations.csv: about 1 kB per realisation.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dpmc-results
  labels:
    app.kubernetes.io/name: dpmc
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 10Gi
