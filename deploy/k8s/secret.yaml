# Tokens (hashed: `sscregd --hash-token TOKEN`) and the TLS pair. Replace the values; keep
# this file out of version control once it holds real ones (or use an external secret store).
apiVersion: v1
kind: Secret
metadata:
  name: sscregd-secret
  labels: {app: sscregd}
type: Opaque
stringData:
  tokens: |
    # tenant role sha256-of-token
    city submitter 0000000000000000000000000000000000000000000000000000000000000000
    dashboard viewer 0000000000000000000000000000000000000000000000000000000000000000
    ops admin 0000000000000000000000000000000000000000000000000000000000000000
  pg-password: "REPLACE-ME"
  tls.crt: |
    -----BEGIN CERTIFICATE-----
    REPLACE-ME
    -----END CERTIFICATE-----
  tls.key: |
    -----BEGIN PRIVATE KEY-----
    REPLACE-ME
    -----END PRIVATE KEY-----
