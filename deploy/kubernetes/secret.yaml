# The credentials: replace these placeholders (or create the Secret with
# `kubectl create secret generic jetsph-secrets --from-literal=...`) before applying.
apiVersion: v1
kind: Secret
metadata:
  name: jetsph-secrets
  labels:
    app.kubernetes.io/name: jetsph
type: Opaque
stringData:
  JETSPH_DATABASE_URL: "postgres://jetsph:CHANGE-ME@postgres.database.svc.cluster.local:5432/jetsph"
  AWS_ACCESS_KEY_ID: "jetsph"
  AWS_SECRET_ACCESS_KEY: "CHANGE-ME"
