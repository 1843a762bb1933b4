# Where the dataset Jobs write their shards and the merged set.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: spall-datasets
  labels:
    app.kubernetes.io/name: spall
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 20Gi
