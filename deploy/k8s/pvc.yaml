# Jobs database, uploads, results and the reference caches. ReadWriteOnce: one daemon owns
# its SQLite queue (several daemons need the PostgreSQL job store and a ReadWriteMany volume).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: sscregd-data
  labels: {app: sscregd}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 200Gi
