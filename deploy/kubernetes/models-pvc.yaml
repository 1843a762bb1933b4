# The model repository every replica reads: ReadWriteMany, so an upload through one replica is a file the others
# load at their next poll (SPALL_MODELS_POLL_S).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: spall-models
  labels:
    app.kubernetes.io/name: spall
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
