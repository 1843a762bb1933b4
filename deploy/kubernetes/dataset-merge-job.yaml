# Joins the shards of dataset-job.yaml into /data/set (manifest.csv, spec.toml, summary.json); it refuses a set with
# a shard missing or twice.
apiVersion: batch/v1
kind: Job
metadata:
  name: spall-dataset-merge
  labels:
    app.kubernetes.io/name: spall-dataset
spec:
  backoffLimit: 1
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
        - name: merge
          image: spall:latest
          imagePullPolicy: IfNotPresent
          command: [sh, -c, 'exec spall dataset merge --out /data/set /data/part-*']
          volumeMounts:
            - name: datasets
              mountPath: /data
      volumes:
        - name: datasets
          persistentVolumeClaim:
            claimName: spall-datasets
