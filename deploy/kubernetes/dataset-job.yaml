# A simulated training set made in shards by an Indexed Job: pod K of N makes the records i with i % N == K into
# /data/part-K (`spall dataset --shard K/N`; each shard's files are byte-identical to the unsharded run's). Then
# dataset-merge-job.yaml joins the parts. Change the preset (or mount a spec and use --spec) and N (completions
# and the --shard denominator) together.
apiVersion: batch/v1
kind: Job
metadata:
  name: spall-dataset
  labels:
    app.kubernetes.io/name: spall-dataset
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 2
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: spall-dataset
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: shard
          image: spall:latest
          imagePullPolicy: IfNotPresent
          args:
            - dataset
            - --preset
            - thesis-table6
            - --out
            - /data/part-$(JOB_COMPLETION_INDEX)
            - --shard
            - $(JOB_COMPLETION_INDEX)/4
            - --threads
            - "1"
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
          volumeMounts:
            - name: datasets
              mountPath: /data
      volumes:
        - name: datasets
          persistentVolumeClaim:
            claimName: spall-datasets
