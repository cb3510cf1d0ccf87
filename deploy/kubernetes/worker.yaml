# The worker nodes: `jetsph worker`, each running JETSPH_WORKERS jobs at a time with
# JETSPH_THREADS_PER_JOB solver threads each (size the CPU request to match). Their port
# answers /healthz (the probes) and /metrics, nothing else. On SIGTERM (a rollout, a scale
# down) a worker takes no new job and hands its running ones back to the queue, where another
# worker starts them again; the grace period covers that.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: jetsph-worker
  labels:
    app.kubernetes.io/name: jetsph
    app.kubernetes.io/component: worker
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: jetsph
      app.kubernetes.io/component: worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: jetsph
        app.kubernetes.io/component: worker
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: "/metrics"
    spec:
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: jetsph
          image: jetsph:latest
          args: ["worker", "--bind", "0.0.0.0:8080"]
          ports:
            - name: health
              containerPort: 8080
          env:
            - name: JETSPH_WORKERS
              value: "1"
            - name: JETSPH_THREADS_PER_JOB
              value: "4"
          envFrom:
            - configMapRef:
                name: jetsph-settings
            - secretRef:
                name: jetsph-secrets
          readinessProbe:
            httpGet: { path: /healthz, port: health }
            periodSeconds: 5
          livenessProbe:
            httpGet: { path: /healthz, port: health }
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests: { cpu: "4", memory: 2Gi }
            limits: { memory: 8Gi }
          volumeMounts:
            - name: scratch
              mountPath: /data
      volumes:
        # Runs write here before their files go to the object store.
        - name: scratch
          emptyDir: {}
