# goat-shards on Kubernetes: an Indexed Job writes disjoint shares of the shards (one per
# completion index, no coordination), then a second Job writes index.json from the stats files.
# Edit the image, the volume and the dataset paths; `kubectl apply -f` this file, wait for
# goat-shards-write to complete, then apply the merge Job (or run it by hand).
# Checked by tools/test.sh with kubernetes-validate (the Kubernetes 1.3x OpenAPI schemas).
apiVersion: batch/v1
kind: Job
metadata:
  name: goat-shards-write
  labels:
    app.kubernetes.io/name: goat-shards
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: goat-shards
    spec:
      restartPolicy: Never
      containers:
        - name: write
          image: ghcr.io/example/goat-data:latest
          # A rerun of an index resumes: complete shards of its share are kept.
          command: ["sh", "-c"]
          args:
            - >-
              goat-shards write /data/sceneflow --out /data/shards
              --worker "$JOB_COMPLETION_INDEX" --workers 16 --quiet
          resources:
            requests:
              cpu: "4"
              memory: 4Gi
            limits:
              memory: 8Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: stereo-datasets
---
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
          # Refuses (exit 2, naming them) while any planned shard is incomplete.
          command: ["goat-shards", "merge", "/data/shards"]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: stereo-datasets
