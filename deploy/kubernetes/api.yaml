# The API nodes: `jetsph serve --workers 0` (no jobs run here), behind one Service. Any
# replica serves any job and streams its progress, wherever it runs (through PostgreSQL's
# NOTIFY). Prometheus scrapes /metrics.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: jetsph-api
  labels:
    app.kubernetes.io/name: jetsph
    app.kubernetes.io/component: api
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: jetsph
      app.kubernetes.io/component: api
  template:
    metadata:
      labels:
        app.kubernetes.io/name: jetsph
        app.kubernetes.io/component: api
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: "/metrics"
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: jetsph
          image: jetsph:latest
          args: ["serve", "--bind", "0.0.0.0:8080", "--workers", "0"]
          ports:
            - name: http
              containerPort: 8080
          envFrom:
            - configMapRef:
                name: jetsph-settings
            - secretRef:
                name: jetsph-secrets
          readinessProbe:
            httpGet: { path: /healthz, port: http }
            periodSeconds: 5
          livenessProbe:
            httpGet: { path: /healthz, port: http }
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests: { cpu: 250m, memory: 256Mi }
            limits: { memory: 1Gi }
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: jetsph-api
  labels:
    app.kubernetes.io/name: jetsph
    app.kubernetes.io/component: api
spec:
  selector:
    app.kubernetes.io/name: jetsph
    app.kubernetes.io/component: api
  ports:
    - name: http
      port: 80
      targetPort: http
