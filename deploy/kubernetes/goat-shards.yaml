# goat-shards on Kubernetes, step 1: an Indexed Job writes disjoint shares of the shards (one
# per completion index, no coordination). Edit the image, the volume and the dataset paths,
# `kubectl apply -f` this file, `kubectl wait --for=condition=complete job/goat-shards-write`,
# then apply goat-shards-merge.yaml. A bad sample makes its index exit 1 (reported in the shard's
# stats) after the others finished; the retries (backoffLimitPerIndex) redo only unfinished
# shards. Checked by crates/goat-cli/tests/it/deploy.rs against the Kubernetes 1.33 OpenAPI schemas.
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
