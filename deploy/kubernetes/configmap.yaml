# The settings every jetsph node shares (each is a `jetsph serve` / `jetsph worker` flag and a
# JETSPH_* variable; see `jetsph serve --help`). Secrets (the database URL, the S3 keys) are in
# secret.yaml.
apiVersion: v1
kind: ConfigMap
metadata:
  name: jetsph-settings
  labels:
    app.kubernetes.io/name: jetsph
data:
  # Results in S3-compatible storage; AWS_ENDPOINT for MinIO or another S3 service (leave it
  # out for AWS S3 itself).
  JETSPH_STORE: "s3://jetsph-results/jobs"
  AWS_ENDPOINT: "http://minio.storage.svc.cluster.local:9000"
  AWS_ALLOW_HTTP: "true"
  AWS_DEFAULT_REGION: "us-east-1"
  JETSPH_DATA_DIR: "/data"
  JETSPH_MAX_QUEUED_JOBS: "1000"
  JETSPH_MAX_PARTICLES: "2000000"
  JETSPH_MAX_WALL_SECONDS: "3600"
  JETSPH_LEASE_SECONDS: "10"
  JETSPH_MAX_ATTEMPTS: "3"
  JETSPH_LOG: "info"
