# Merge the shards once the shards Job is complete (submit.sh waits for it). merge refuses shards
# of another campaign, version, seed count or data, and names missing or unfinished shards.
apiVersion: batch/v1
kind: Job
metadata:
  name: dpmc-merge
  labels:
    app.kubernetes.io/name: dpmc
    app.kubernetes.io/component: merge
spec:
  completions: 1
  backoffLimit: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: dpmc
        app.kubernetes.io/component: merge
    spec:
      restartPolicy: Never
      containers:
        - name: dpmc
          image: ghcr.io/your-org/dpmc:0.1.0
          args:
            - merge
            - /results/run
            - --campaign
            - /campaigns/campaign.toml
            - --out
            - /results/run/merged
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
            - name: campaign
              mountPath: /campaigns
              readOnly: true
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: dpmc-results
        - name: campaign
          configMap:
            name: dpmc-campaign
