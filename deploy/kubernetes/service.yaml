apiVersion: v1
kind: Service
metadata:
  name: spall
  labels:
    app.kubernetes.io/name: spall
spec:
  selector:
    app.kubernetes.io/name: spall
  ports:
    - name: http
      port: 80
      targetPort: http
