# spall serve, two replicas behind the Service. Models live on the shared claim `spall-models`; each replica's data
# folder (job records, upload scratch) is its own emptyDir, since job records belong to the replica that runs them.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: spall
  labels:
    app.kubernetes.io/name: spall
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: spall
  template:
    metadata:
      labels:
        app.kubernetes.io/name: spall
    spec:
      # Longer than SPALL_SHUTDOWN_GRACE_S, so a replica finishes its requests before the kubelet kills it.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      initContainers:
        # The first replica to start puts the image's shipped models on the empty claim, each by a rename so no
        # replica ever reads half a file.
        - name: seed-models
          image: spall:latest
          imagePullPolicy: IfNotPresent
          command:
            - sh
            - -c
            - |
              for f in /var/lib/spall/models/*.spall; do
                n=$(basename "$f")
                [ -e "/models/$n" ] || { cp "$f" "/models/.$n.tmp-seed" && mv "/models/.$n.tmp-seed" "/models/$n"; }
              done
          volumeMounts:
            - name: models
              mountPath: /models
      containers:
        - name: spall
          image: spall:latest
          imagePullPolicy: IfNotPresent
          args: [serve]
          ports:
            - name: http
              containerPort: 8080
          env:
            - name: SPALL_ADDR
              value: 0.0.0.0:8080
            - name: SPALL_MODELS_DIR
              value: /var/lib/spall/shared-models
            - name: SPALL_MODELS_POLL_S
              value: "5"
            - name: SPALL_DATA_DIR
              value: /var/lib/spall/data
            - name: SPALL_ADMIN_TOKEN_FILE
              value: /run/secrets/spall/token
            - name: SPALL_SHUTDOWN_GRACE_S
              value: "20"
            - name: SPALL_LOG_FORMAT
              value: json
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: models
              mountPath: /var/lib/spall/shared-models
            - name: data
              mountPath: /var/lib/spall/data
            - name: admin-token
              mountPath: /run/secrets/spall
              readOnly: true
      volumes:
        - name: models
          persistentVolumeClaim:
            claimName: spall-models
        - name: data
          emptyDir:
            sizeLimit: 2Gi
        - name: admin-token
          secret:
            secretName: spall-admin
            optional: true
