# The shards of one dpmc campaign as a Kubernetes Indexed Job: pod k (JOB_COMPLETION_INDEX = k,
# from 0) runs shard k+1 of DPMC_SHARDS into /results/run/shard-(k+1)-of-N. Keep
# spec.completions and DPMC_SHARDS equal. A pod that fails or is evicted is retried and resumes
# from its partial file; SIGTERM (eviction, deletion) makes dpmc stop after flushing.
apiVersion: batch/v1
kind: Job
metadata:
  name: dpmc-shards
  labels:
    app.kubernetes.io/name: dpmc
    app.kubernetes.io/component: shards
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 3
  maxFailedIndexes: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: dpmc
        app.kubernetes.io/component: shards
    spec:
      restartPolicy: Never
      terminationGracePeriodSeconds: 120
      containers:
        - name: dpmc
          image: ghcr.io/your-org/dpmc:0.1.0
          args:
            - run
            - /campaigns/campaign.toml
            - --shard
            - auto
            - --out
            - /results/run
            - --backend
            - auto
          env:
            - name: DPMC_SHARDS
              value: "8"
            - name: DPMC_PROGRESS_SECONDS
              value: "60"
          resources:
            requests:
              cpu: "4"
              memory: 2Gi
            limits:
              cpu: "4"
              memory: 4Gi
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
