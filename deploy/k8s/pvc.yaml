# Uploads, results and the reference caches, shared by every replica: ReadWriteMany (NFS,
# CephFS, a cloud file store). The job queue itself is in PostgreSQL.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: sscregd-data
  labels: {app: sscregd}
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 200Gi
