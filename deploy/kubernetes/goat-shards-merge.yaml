# goat-shards on Kubernetes, step 2, after goat-shards-write completed: index.json from the
# stats files. Merge refuses (exit 2, naming them) while any planned shard is incomplete.
apiVersion: batch/v1
kind: Job
metadata:
  name: goat-shards-merge
  labels:
    app.kubernetes.io/name: goat-shards
spec:
  completions: 1
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: ghcr.io/example/goat-data:latest
          command: ["goat-shards", "merge", "/data/shards"]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: stereo-datasets
